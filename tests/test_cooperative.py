"""The cooperative pivot's contrast case: the box two quads pivot together (2.0 kg, physics.md
§13.3, flown in `crates/hydrus_sim/tests/coop_mission.rs`) is refused for one quad before
take-off."""

import pytest

import hydrus_pivot as hp
from hydrus_pivot.experiments import pivot

#: The box of the cooperative ground case: the paper's shape at 2.0 kg, 1.35x the quad's
#: single-robot pivot limit of 1.48 kg (physics.md §12).
COOP_BOX = hp.BoxParams.paper().replace(mass=2.0)


def test_one_quad_refuses_the_cooperative_box_before_take_off() -> None:
    with pytest.raises(hp.InfeasibleError, match=r"torque limit|thrust out of limits"):
        pivot.run(box=COOP_BOX)

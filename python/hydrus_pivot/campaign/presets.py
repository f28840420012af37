"""Built-in campaigns (``hydrus-pivot sweep --preset NAME``)."""

from __future__ import annotations

from ..errors import InvalidParamsError
from .spec import CampaignSpec

__all__ = ["PRESETS", "preset"]

#: The preset specs by name, as TOML.
PRESETS: dict[str, str] = {
    # Where pivoting works: the box's mass against the ground friction, three seeds each.
    "robustness": """
name = "robustness"
experiment = "pivot"
seed = 0
replicates = 3

[grid]
"box.mass" = { start = 0.6, stop = 1.6, step = 0.2 }
"box.mu" = { start = 0.3, stop = 1.0, step = 0.1 }
""",
    # The model error the admittance is there for: the believed box length (so the assumed
    # pivot edge) and mass against the true paper box.
    "model-error": """
name = "model-error"
experiment = "pivot"
seed = 0
replicates = 2

[grid]
"believed.length" = [1.0, 1.05, 1.08, 1.11, 1.14, 1.2]
"believed.mass" = [0.6, 0.8, 1.0, 1.2]
""",
    # The robust pivot's ablation (docs/physics.md §8.7): every case of a box that is not what
    # the robot believes, flown by five controllers on the same three noise seeds.
    "robust-ablation": """
name = "robust-ablation"
experiment = "robust"

[grid]
case = ["exact", "length+3cm", "length-3cm", "pivot+3cm", "mass+20%", "mass-20%", "mu0.4",
        "mu0.8", "push_x", "push_y"]
controller = ["position", "paper_xz", "polar", "polar_est", "default"]
noise_seed = [0, 1, 2]
""",
    # Faults (docs/physics.md §15): every kind at three severities from three onsets, three
    # seeds each (459 runs, each with its healthy twin: outcome, response and how much the
    # fault changed the flight per row, the success map by kind and severity in the report).
    "faults": """
name = "faults"
experiment = "pivot"
seed = 0
replicates = 3

[fixed]
healthy_twin = true

[grid]
"fault.kind" = ["rotor", "motor_lag", "mocap_dropout", "mocap_latency", "mocap_outlier",
                "ft_bias", "ft_drift", "ft_spike", "ft_saturation", "ft_dropout", "gyro_bias",
                "encoder_bias", "servo_stall", "servo_compliance", "command_latency", "wind",
                "slippery_floor"]
"fault.severity" = ["mild", "realistic", "severe"]
"fault.onset" = ["hover", "early_pivot", "late_pivot"]
""",
    # A complete rotor loss (docs/physics.md §15): each rotor of the quad at 0 % from each
    # onset, three seeds each (36 runs; the response and the robot's impact speed per row).
    "rotor-loss": """
name = "rotor-loss"
experiment = "pivot"
seed = 0
replicates = 3

[grid]
"fault.kind" = ["rotor"]
"fault.efficiency" = [0.0]
"fault.rotor" = [0, 1, 2, 3]
"fault.onset" = ["hover", "early_pivot", "late_pivot"]
""",
}


def preset(name: str) -> CampaignSpec:
    """The preset campaign ``name`` (:data:`PRESETS`).

    Raises:
        InvalidParamsError: If there is no such preset.
    """
    if name not in PRESETS:
        raise InvalidParamsError(f"invalid preset {name!r}: one of {', '.join(sorted(PRESETS))}")
    return CampaignSpec.from_toml_str(PRESETS[name])

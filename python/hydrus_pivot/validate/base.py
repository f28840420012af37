"""What the validation checks share: the scene they simulate (:class:`Setup`), the compared
quantity (:class:`Row`), a check's result (:class:`Check`) and the optional MuJoCo package."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from .. import _core

__all__ = ["Check", "Row", "Setup", "mujoco_module"]


def mujoco_module() -> Any | None:
    """The ``mujoco`` package, or None when it is not installed."""
    try:
        import mujoco  # type: ignore[import-untyped,unused-ignore]
    except ImportError:
        return None
    return mujoco


@dataclass(frozen=True)
class Setup:
    """What the checks simulate.

    Attributes:
        robot: The robot (default ``RobotParams.hydrus()``).
        box: The box of the closed forms and of MuJoCo (default ``BoxParams.paper()``).
        sim: Simulation parameters of both engines (default: ``SimParams`` without sensor
            noise; the checks read ground truth).
        ours_box: The box of hydrus_pivot's world; None: ``box``. Differs only when a test
            breaks our physics on purpose and expects the checks to fail.
        use_mujoco: False runs without MuJoCo even when it is installed.
    """

    robot: _core.RobotParams = field(default_factory=_core.RobotParams.hydrus)
    box: _core.BoxParams = field(default_factory=_core.BoxParams.paper)
    sim: _core.SimParams = field(default_factory=lambda: _core.SimParams(noise=False))
    ours_box: _core.BoxParams | None = None
    use_mujoco: bool = True

    @property
    def our_box(self) -> _core.BoxParams:
        """The box of hydrus_pivot's world."""
        return self.ours_box if self.ours_box is not None else self.box

    @property
    def far_robot(self) -> list[float]:
        """A root position that keeps the robot (standing, rotors off) away from the box, m."""
        return [self.box.length + 5.0, 0.0, self.robot.leg_length]

    def mujoco(self) -> Any | None:
        """The ``mujoco`` package when it is installed and wanted, else None."""
        return mujoco_module() if self.use_mujoco else None


@dataclass
class Row:
    """One compared quantity.

    Attributes:
        quantity: What it is.
        unit: Its unit.
        closed: The closed form; None when there is none (the engines are then compared with
            each other: MuJoCo is the reference of hydrus_pivot's error).
        mujoco: MuJoCo's value; None when MuJoCo did not run or cannot model it.
        ours: hydrus_pivot's value.
        tolerance: The largest accepted error, in ``unit``.
    """

    quantity: str
    unit: str
    closed: float | None
    mujoco: float | None
    ours: float
    tolerance: float

    @property
    def reference(self) -> float | None:
        """What the errors are taken against: the closed form, else MuJoCo."""
        return self.closed if self.closed is not None else self.mujoco

    @property
    def ours_error(self) -> float | None:
        """hydrus_pivot minus the reference (None without one)."""
        ref = self.reference
        return None if ref is None else self.ours - ref

    @property
    def mujoco_error(self) -> float | None:
        """MuJoCo minus the closed form (None without either)."""
        if self.closed is None or self.mujoco is None:
            return None
        return self.mujoco - self.closed

    @property
    def passed(self) -> bool:
        """Both errors within the tolerance (NaN fails); a row without a reference fails."""
        errs = [e for e in (self.ours_error, self.mujoco_error) if e is not None]
        if self.reference is None:
            return False
        return all(abs(e) <= self.tolerance for e in errs)


@dataclass
class Check:
    """The result of one check.

    Attributes:
        key: Short name (the JSON key and the plot's file name).
        title: Its heading.
        method: How it was measured, the closed form and the reason for each tolerance
            (Markdown).
        rows: The compared quantities.
        mujoco: ``"ran"``, ``"not installed"`` or why MuJoCo cannot take part.
        notes: Measured differences and their explanation (Markdown lines).
        series: What the plot draws (arrays by name).
        plot: Draws ``series`` into a PNG at the given path, or None.
    """

    key: str
    title: str
    method: str
    rows: list[Row]
    mujoco: str
    notes: list[str] = field(default_factory=list)
    series: dict[str, Any] = field(default_factory=dict)
    plot: Callable[[Check, Any], None] | None = None

    @property
    def ran(self) -> bool:
        """The check compared something (a check against MuJoCo alone has no rows without it)."""
        return bool(self.rows)

    @property
    def passed(self) -> bool:
        """Every row passed (vacuously true for a check that did not run: see :attr:`ran`)."""
        return all(r.passed for r in self.rows)

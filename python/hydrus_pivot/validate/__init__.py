"""Physics validation: hydrus_pivot's world against closed forms and against MuJoCo.

``hydrus-pivot validate [--quick] [--out DIR]`` (or :func:`run` then :func:`write`) runs the
checks of :mod:`~hydrus_pivot.validate.checks` and writes ``validation.md`` (a table per
check: quantity, closed form, MuJoCo, hydrus_pivot, the errors, the tolerance and its reason),
``validation.json`` and one plot per check that has one. MuJoCo comes with the optional extra
``pip install hydrus-pivot[validate]``; without it the MuJoCo columns say so and the
closed-form comparisons still run. The MuJoCo model is built from the rapier world itself
(:func:`~hydrus_pivot.validate.mjcf.world_mjcf`, also used by ``benchmarks/bench_sim.py``).
"""

from __future__ import annotations

from .checks import CHECKS, Check, Row, Setup, mujoco_module
from .mjcf import world_mjcf
from .report import Validation, as_dict, markdown, run, write

__all__ = [
    "CHECKS",
    "Check",
    "Row",
    "Setup",
    "Validation",
    "as_dict",
    "markdown",
    "mujoco_module",
    "run",
    "world_mjcf",
    "write",
]

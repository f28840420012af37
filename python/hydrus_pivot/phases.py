"""The pivot mission's phases as logged in ``ctrl_phase``: their names and numbers."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ._core import PHASES
from .errors import InvalidParamsError

__all__ = ["PHASES", "in_phases", "phase_index"]


def phase_index(name: str) -> int:
    """The number logged in ``ctrl_phase`` for the mission phase ``name`` (``PHASES``).

    Raises:
        InvalidParamsError: If ``name`` is not a phase of the mission.
    """
    try:
        return PHASES.index(name)
    except ValueError:
        raise InvalidParamsError(f"invalid phase {name!r}: one of {', '.join(PHASES)}") from None


def in_phases(phase: npt.ArrayLike, *names: str) -> npt.NDArray[np.bool_]:
    """Mask of the samples of a logged ``ctrl_phase`` series that are in one of ``names``."""
    return np.isin(np.asarray(phase).astype(int), [phase_index(n) for n in names])

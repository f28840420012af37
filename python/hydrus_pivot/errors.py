"""The exception tree of hydrus_pivot; errors raised from Rust map onto these classes."""

from __future__ import annotations

from typing import Any

__all__ = [
    "HydrusError",
    "InfeasibleError",
    "Interrupted",
    "InvalidParamsError",
    "OutputError",
    "as_choice",
    "as_float_array",
    "as_number",
    "expect_type",
]


class HydrusError(Exception):
    """Base class of every error raised by hydrus_pivot."""


class InvalidParamsError(HydrusError, ValueError):
    """Bad input: NaN/inf, a non-positive mass or length, a wrong shape, a value out of range.

    The message names the field (e.g. ``links[1].mass``) and the offending value.
    """


class InfeasibleError(HydrusError):
    """A well-posed request without a solution: no force plan, no grasp, thrust saturation."""


class OutputError(HydrusError, OSError):
    """A run folder that cannot be used: it holds files (and overwriting was not asked for), it
    is the current folder or a file, or it cannot be created or written.

    The message names the folder as it was given. Raised before anything is run or written.
    """


def as_number(field: str, value: object) -> float:
    """``value`` as a float, or an :class:`InvalidParamsError` naming ``field``.

    For the Python-side arguments that reach Rust as numbers (``float("a")`` would raise a bare
    ``ValueError``, ``float(None)`` a ``TypeError``). Finiteness and ranges are checked in Rust.
    """
    if isinstance(value, bool):
        raise InvalidParamsError(f"invalid `{field}` = {value!r}: must be a number, not a bool")
    number: Any = value  # float() takes what it takes; a failure is reported below
    try:
        return float(number)
    except (TypeError, ValueError, OverflowError):
        raise InvalidParamsError(f"invalid `{field}` = {value!r}: must be a number") from None


def as_choice(field: str, value: object, choices: tuple[str, ...]) -> str:
    """``value`` if it is one of ``choices``, or an :class:`InvalidParamsError` naming ``field``."""
    if not isinstance(value, str) or value not in choices:
        allowed = " or ".join(f'"{c}"' for c in choices)
        raise InvalidParamsError(f"invalid `{field}` = {value!r}: must be {allowed}")
    return value


def expect_type(field: str, value: object, cls: type) -> None:
    """An :class:`InvalidParamsError` naming ``field`` unless ``value`` is a ``cls``."""
    if not isinstance(value, cls):
        raise InvalidParamsError(
            f"invalid `{field}` = {value!r}: expected {cls.__name__}, got {type(value).__name__}"
        )


def as_float_array(field: str, value: object) -> Any:
    """``value`` as a float64 numpy array, or an :class:`InvalidParamsError` naming ``field``.

    Shapes and finiteness are checked in Rust; this only turns numpy's own conversion errors
    (``np.asarray("", dtype=float)``) into the project's.
    """
    import numpy as np

    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise InvalidParamsError(
            f"invalid `{field}` = {value!r}: must be an array of numbers"
        ) from None


class Interrupted(KeyboardInterrupt):
    """A run stopped by Ctrl-C (SIGINT) or SIGTERM once it had saved what it could; its message
    says what was kept (e.g. the finished rows of a campaign), and :attr:`signal_name` which
    signal stopped it."""

    def __init__(self, message: str = "", signal_name: str = "SIGINT") -> None:
        super().__init__(message)
        self.signal_name = signal_name

"""The exception tree of hydrus_pivot; errors raised from Rust map onto these classes."""

from __future__ import annotations

__all__ = ["HydrusError", "InfeasibleError", "InvalidParamsError", "OutputError"]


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

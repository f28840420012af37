"""The ``hydrus-pivot`` subcommands.

A subcommand is a :class:`Command`: its name and help, the shared flag groups it takes
(:class:`Flags`: robot, box, seed, out, defined once in :mod:`hydrus_pivot.cli`), its own
flags, how it runs from the parsed arguments and the :class:`Context` the shared groups resolve
to, and the :class:`Report` it prints. ``model``, ``plan`` and ``optimize`` are declared in
:mod:`~hydrus_pivot.commands.builtin`; every experiment declares its own as ``COMMAND`` in its
module under :mod:`hydrus_pivot.experiments`, and :func:`hydrus_pivot.cli.registry` finds it
there: adding an experiment touches that one file.
"""

from __future__ import annotations

from . import framework
from .framework import *  # noqa: F403  (the framework's public names, listed once there)

__all__ = framework.__all__

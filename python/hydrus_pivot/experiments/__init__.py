"""The paper's experiments, each a function ``run`` returning a :class:`RunResult`.

- :mod:`.admittance` — Sec. VII-B: a human pushes the held bar, with and without admittance.
- :mod:`.compensation` — Sec. VII-A: a payload suddenly grasped and released, with and without
  contact-wrench compensation.
- :mod:`.hover` — hover (and in-flight transformation) with the shape-aware LQI.
- :mod:`.pivot` — Sec. VII-C: the pivoting mission end to end.

Each module also declares its ``hydrus-pivot`` subcommand as ``COMMAND`` (a
:class:`~hydrus_pivot.commands.Command`); the command line finds every module here that has
one, so a new experiment is one new module.
"""

from .common import RunResult

__all__ = ["RunResult"]

"""The paper's experiments, each a function returning a :class:`RunResult`.

- :mod:`.compensation` — Sec. VII-A: a payload suddenly grasped and released, with and without
  contact-wrench compensation.
- :mod:`.hover` — hover (and in-flight transformation) with the shape-aware LQI.
"""

from .common import RunResult

__all__ = ["RunResult"]

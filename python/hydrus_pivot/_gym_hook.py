"""``HydrusPivot-v0`` registered with Gymnasium by ``import hydrus_pivot`` alone, at no import
cost when Gymnasium is not used.

Gymnasium 1.x has no plugin entry point: an env id exists once ``gymnasium.register`` ran. When
Gymnasium is imported already, :func:`install` registers the id at once; when it is installed
but not imported, a finder on ``sys.meta_path`` waits for its import (then registers and
removes itself), so a program that never imports Gymnasium does not pay for it; without
Gymnasium it does nothing.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import importlib.util
import sys
from collections.abc import Sequence
from types import ModuleType

__all__ = ["install"]


def _register() -> None:
    from .envs.registration import register_envs

    register_envs()


class _RegisterAfter(importlib.abc.Loader):
    """Gymnasium's own loader, then the registration."""

    def __init__(self, inner: importlib.abc.Loader) -> None:
        self._inner = inner

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        return self._inner.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        self._inner.exec_module(module)
        _register()


class _GymnasiumFinder(importlib.abc.MetaPathFinder):
    """Finds nothing itself: on the import of ``gymnasium`` it takes itself off
    ``sys.meta_path`` and wraps the real spec's loader in :class:`_RegisterAfter`."""

    def find_spec(
        self,
        fullname: str,
        path: Sequence[str] | None,
        target: ModuleType | None = None,
    ) -> importlib.machinery.ModuleSpec | None:
        if fullname != "gymnasium":
            return None
        if self in sys.meta_path:
            sys.meta_path.remove(self)
        spec = importlib.util.find_spec(fullname)
        if spec is not None and spec.loader is not None:
            spec.loader = _RegisterAfter(spec.loader)
        return spec


def install() -> None:
    """Registers ``HydrusPivot-v0`` now (Gymnasium imported), on Gymnasium's import
    (installed), or never (not installed)."""
    if "gymnasium" in sys.modules:
        _register()
    elif importlib.util.find_spec("gymnasium") is not None and not any(
        isinstance(f, _GymnasiumFinder) for f in sys.meta_path
    ):
        sys.meta_path.insert(0, _GymnasiumFinder())

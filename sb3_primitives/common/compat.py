"""Old import paths of the package's modules (before 0.8's layout), kept for one release.

Saved models pickle class paths such as ``sb3_primitives.transfer.PrimitiveFreezingAdam`` or
``sb3_primitives.policies.InfoBottleneckEnsemblePolicy``; :func:`install` lets ``import sb3_primitives.transfer``
return the module's new home (``sb3_primitives.tools.transfer``) with a ``DeprecationWarning``, so those models
load and old scripts run. No file stands at the old paths.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
import types
import warnings
from collections.abc import Sequence

#: old module -> its module since 0.8
MOVED_MODULES: dict[str, str] = {
    **{f"sb3_primitives.{name}": f"sb3_primitives.common.{name}" for name in (
        "buffers", "checks", "distributions", "ensemble", "files", "losses", "on_policy", "policies", "progress",
        "vec_env")},
    **{f"sb3_primitives.{name}": f"sb3_primitives.tools.{name}" for name in ("continual", "transfer")},
    **{f"sb3_primitives.{name}": f"sb3_primitives.analysis.{name}" for name in (
        "callbacks", "evaluation", "logs", "plots", "usage", "video")},
    "sb3_primitives.experiments.cli": "sb3_primitives.cli.reproduce",
}


class MovedModuleFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """A meta-path finder that imports a moved module under its old name (the same module object)."""

    def find_spec(
        self, fullname: str, path: Sequence[str] | None = None, target: types.ModuleType | None = None
    ) -> importlib.machinery.ModuleSpec | None:
        if fullname not in MOVED_MODULES:
            return None
        return importlib.util.spec_from_loader(fullname, self)

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> types.ModuleType:
        new = MOVED_MODULES[spec.name]
        warnings.warn(f"{spec.name} moved to {new} (0.8); the old path goes in 0.9", DeprecationWarning, stacklevel=2)
        return importlib.import_module(new)

    def exec_module(self, module: types.ModuleType) -> None:
        """The module was executed under its new name."""


def install() -> None:
    """Put :class:`MovedModuleFinder` on ``sys.meta_path`` (idempotent)."""
    if not any(isinstance(finder, MovedModuleFinder) for finder in sys.meta_path):
        sys.meta_path.append(MovedModuleFinder())


__all__ = ["MOVED_MODULES", "MovedModuleFinder", "install"]

"""The module paths of 0.1.0 that moved into the layer packages in 0.2.0.

``sparse_meshfree.boundary``, ``sparse_meshfree.solve``, ``sparse_meshfree.scene``
and the other modules in :data:`MOVED` still import: each is a stand-in
module (registered in ``sys.modules`` when the package is imported) whose
names are those of its new home, each handed out with a ``DeprecationWarning``
that says where it lives now. Registering the stand-ins up front, rather than
through an import hook, keeps ``import sparse_meshfree.solve`` from rebinding
the package's ``solve`` function to a module.
"""

from __future__ import annotations

import importlib
import sys
import types
import warnings

__all__ = ["MOVED", "install"]

#: Old module (under ``sparse_meshfree.``) -> the modules that hold its names now,
#: searched in this order.
MOVED = {
    "boundary": ("solvers.boundary",),
    "solve": ("solvers", "solvers.amg", "solvers.properties", "solvers.base"),
    "problems": ("paper.problems",),
    "verification": ("paper.verification",),
    "reproduction": ("paper.reproduction",),
    "investigation": ("paper.investigation",),
    "report": ("paper.report", "paper.evidence"),
    "figures": ("paper.figures",),
    "comparison": ("paper.comparison",),
    "scene": ("scenes.schema",),
    "expressions": ("scenes.expressions",),
    "scene_run": ("scenes.runner", "scenes.namespace"),
    "scene_problems": ("scenes.problems",),
    "scene_output": ("scenes.output",),
    "storage": ("scenes.storage",),
}


class MovedModule(types.ModuleType):
    """Stand-in for a moved module: forwards every name, with a ``DeprecationWarning``."""

    def __init__(self, package: str, old: str, targets: tuple[str, ...]):
        super().__init__(f"{package}.{old}",
                         f"Moved to {', '.join(targets)} (see docs/architecture.md).")
        self._package = package
        self._targets = targets

    def _homes(self):
        for t in self._targets:
            yield importlib.import_module(f"{self._package}.{t}")

    def __getattr__(self, name: str):
        if name.startswith("__"):
            raise AttributeError(name)
        for home in self._homes():
            if hasattr(home, name):
                warnings.warn(f"{self.__name__} is deprecated: import {name} from "
                              f"{home.__name__}", DeprecationWarning, stacklevel=2)
                return getattr(home, name)
        raise AttributeError(f"module {self.__name__!r} (moved to {', '.join(self._targets)}) "
                             f"has no attribute {name!r}")

    def __dir__(self):
        names = set()
        for home in self._homes():
            names.update(getattr(home, "__all__", ()))
        return sorted(names)


def install(package: str) -> None:
    """Register the stand-ins of :data:`MOVED` under ``package`` in ``sys.modules``."""
    for old, targets in MOVED.items():
        sys.modules.setdefault(f"{package}.{old}", MovedModule(package, old, targets))

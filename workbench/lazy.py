"""Lazy re-exports for the package's ``__init__`` files (PEP 562): a name's module loads on its first use."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping

__all__: list[str] = []  # internal: not re-exported


def attach(package: str, location: Mapping[str, str]) -> tuple[list[str], Callable, Callable]:
    """``(__all__, __getattr__, __dir__)`` for ``package`` whose public names live in ``location[name]`` modules."""

    def __getattr__(name: str):
        module = location.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(location))

    return sorted(location), __getattr__, __dir__

"""Lazy package exports (PEP 562), one mechanism for every package that has them.

A package names what it offers and where each name lives; a name's module is imported on first
use. The CLI mounts every method's command module at start-up, so a package that imported its
network eagerly would load torch for ``ggn-bench --help``.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable
from typing import Any


def lazy_exports(package: str, where: dict[str, str], hint: str = "") -> tuple[list[str], Callable, Callable]:
    """``(__all__, __getattr__, __dir__)`` for ``package``, to assign at its module level.

    ``where`` maps each name to its module, relative to ``package`` (``".config"``) or absolute,
    with ``":attribute"`` when the attribute is named differently there. A resolved name is kept
    in the package, so later lookups are plain attribute reads. ``hint`` is appended to the
    error for a name that is not exported."""
    names = sorted(where)

    def __getattr__(name: str) -> Any:
        target = where.get(name)
        if target is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}{hint}")
        module, _, attr = target.partition(":")
        value = getattr(importlib.import_module(module, package), attr or name)
        vars(sys.modules[package])[name] = value
        return value

    def __dir__() -> list[str]:
        return names

    return names, __getattr__, __dir__

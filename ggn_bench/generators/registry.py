"""Method names -> generator factories: built-ins plus the ``ggn_bench.generators`` entry points.

A third-party package adds a method with no change here::

    [project.entry-points."ggn_bench.generators"]
    mymethod = "mypkg.grasping:MyGenerator"   # a class taking **options
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from importlib.metadata import entry_points
from typing import Any

from ggn_bench.errors import GGNError
from ggn_bench.generators.base import Generator

ENTRY_POINT_GROUP = "ggn_bench.generators"

# name -> "module:attribute", imported on first use so that listing methods stays cheap
BUILTINS: dict[str, str] = {
    "graspgraphnet": "ggn_bench.graspgraphnet.generator:GraspGraphNetGenerator",
    "heuristic": "ggn_bench.generators.heuristic:HeuristicGenerator",
    "random": "ggn_bench.generators.random_grasps:RandomGenerator",
    "replay": "ggn_bench.generators.replay:ReplayGenerator",
}


def _load(target: str) -> Callable[..., Generator]:
    import importlib

    module, _, attr = target.partition(":")
    return getattr(importlib.import_module(module), attr)


def available_methods() -> dict[str, str]:
    """Every method name and where it comes from."""
    methods = dict(BUILTINS)
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        methods.setdefault(ep.name, ep.value)
    return methods


def create_generator(name: str, **options: Any) -> Generator:
    """A generator by registered name, or by ``package.module:Class`` for quick experiments."""
    methods = available_methods()
    if name not in methods and ":" in name:
        methods[name] = name
    if name not in methods:
        raise GGNError(f"unknown method '{name}'; available: {', '.join(sorted(methods))}")
    try:
        factory = _load(methods[name])
    except (ImportError, AttributeError) as exc:
        raise GGNError(f"method '{name}': cannot import {methods[name]} ({exc})") from None
    try:
        gen = factory(**options)
    except TypeError as exc:
        raise GGNError(f"method '{name}': bad options {options} ({exc})") from None
    if not isinstance(gen, Generator):
        raise GGNError(f"method '{name}' ({methods[name]}) does not implement the Generator interface")
    return gen


def option_default(name: str, option: str) -> Any | None:
    """The default value of a method's ``--opt`` option, read off its factory's signature.

    ``None`` when the method, the option or its default is unknown (or the method does not
    import here): a report that places a default-options run on a sweep needs the value the
    run actually used, and guessing would put the point at the wrong x.
    """
    target = available_methods().get(name)
    if target is None:
        return None
    try:
        parameter = inspect.signature(_load(target)).parameters.get(option)
    except (ImportError, AttributeError, TypeError, ValueError):
        return None
    if parameter is None or parameter.default is inspect.Parameter.empty:
        return None
    return parameter.default

"""Method names -> generator factories: built-ins plus the ``ggn_bench.generators`` entry points.

A third-party package adds a method with no change here::

    [project.entry-points."ggn_bench.generators"]
    mymethod = "mypkg.grasping:MyGenerator"   # a class taking **options
"""

from __future__ import annotations

import difflib
import inspect
import types
import typing
from collections.abc import Callable
from importlib.metadata import entry_points
from typing import Any

from ggn_bench.errors import GGNError
from ggn_bench.generators.base import Generator
from ggn_bench.ranges import FINITE

ENTRY_POINT_GROUP = "ggn_bench.generators"

# name -> "module:attribute", imported on first use so that listing methods stays cheap. The
# learned methods (graspgraphnet and the baselines) are entry points, registered in pyproject.toml
# exactly as a third party's method is; these are the analytic ones that every install has.
BUILTINS: dict[str, str] = {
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


def parse_options(items: list[str], flag: str = "--opt") -> dict[str, Any]:
    """``key=value`` method options; values parsed as YAML scalars (1 -> int, 0.5 -> float, true -> bool)."""
    import yaml

    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise GGNError(f"{flag} expects key=value, got '{item}'")
        try:
            out[key.strip()] = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            problem = " ".join(str(getattr(exc, "problem", None) or exc).split())
            raise GGNError(f"{flag} {key.strip()}: value '{value}' is not valid YAML ({problem}); "
                           f"quote a string, e.g. {key.strip()}='\"{value}\"'") from None
    return out


def _factory(name: str) -> tuple[str, Callable[..., Generator]]:
    """(where it comes from, the factory) of a registered method or a ``package.module:Class``."""
    methods = available_methods()
    if name not in methods and ":" in name:
        methods[name] = name
    if name not in methods:
        raise GGNError(f"unknown method '{name}'; available: {', '.join(sorted(methods))}")
    try:
        return methods[name], _load(methods[name])
    except (ImportError, AttributeError) as exc:
        raise GGNError(f"method '{name}': cannot import {methods[name]} ({exc})") from None


def checked_options(name: str, options: dict[str, Any]) -> dict[str, Any]:
    """``options`` of method ``name`` as :func:`check_options` leaves them, without building the
    generator (no checkpoint is loaded): for a command that builds it later, in its workers."""
    return check_options(name, _factory(name)[1], options)


def create_generator(name: str, **options: Any) -> Generator:
    """A generator by registered name, or by ``package.module:Class`` for quick experiments."""
    target, factory = _factory(name)
    options = check_options(name, factory, options)
    try:
        gen = factory(**options)
    except GGNError:
        raise
    except (TypeError, ValueError) as exc:
        raise GGNError(f"method '{name}': bad options {options} ({exc})") from None
    if not isinstance(gen, Generator):
        raise GGNError(f"method '{name}' ({target}) does not implement the Generator interface")
    return gen


def option_defaults(name: str) -> dict[str, Any]:
    """Every named ``--opt`` option of a method with a JSON-representable default, read off its
    factory's signature (recorded in each run, so that a report never asks today's code)."""
    target = available_methods().get(name)
    if target is None:
        return {}
    named, _, _ = _parameters(_load(target))
    return {k: p.default for k, p in named.items()
            if p.default is not inspect.Parameter.empty and isinstance(p.default, str | int | float | bool | None)}


# ---- --opt checking -------------------------------------------------------------------------------
_KEYWORD = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)


def _parameters(factory: Callable[..., Any]) -> tuple[dict[str, inspect.Parameter], bool, dict[str, Any]]:
    """(named options, whether it also takes **kwargs, type hints) of a generator factory."""
    target = factory.__init__ if inspect.isclass(factory) else factory
    try:
        sig = inspect.signature(factory)
    except (TypeError, ValueError):
        return {}, True, {}
    try:
        hints = typing.get_type_hints(target)
    except Exception:  # unresolvable annotations: check names only
        hints = {}
    named = {k: p for k, p in sig.parameters.items() if p.kind in _KEYWORD}
    takes_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in sig.parameters.values())
    return named, takes_any, hints


def _expected_types(parameter: inspect.Parameter, hint: Any) -> tuple[type, ...] | None:
    """The scalar types an option accepts (None: anything), from its annotation or default."""
    if hint is not None:
        args = _union_args(hint)
        scalars = tuple(a for a in args if a in (bool, int, float, str))
        if scalars and len(scalars) + (type(None) in args) == len(args):
            return scalars + ((type(None),) if type(None) in args else ())
        return None
    default = parameter.default
    if default is inspect.Parameter.empty or default is None:
        return None
    return (type(default),) if type(default) in (bool, int, float, str) else None


def _union_args(hint: Any) -> tuple[Any, ...]:
    return typing.get_args(hint) if typing.get_origin(hint) in (typing.Union, types.UnionType) else (hint,)


def _fixed_tuple(hint: Any) -> tuple[tuple[type, ...], bool] | None:
    """(element types, whether None is allowed too) of an option annotated ``tuple[float, float]``
    (``| None``): a value of that many numbers, none ignored; None for any other annotation."""
    if hint is None:
        return None
    args = _union_args(hint)
    tuples = [a for a in args if typing.get_origin(a) is tuple]
    if len(tuples) != 1 or len(tuples) + (type(None) in args) != len(args):
        return None
    items = typing.get_args(tuples[0])
    if not items or Ellipsis in items or not all(t in (bool, int, float, str) for t in items):
        return None
    return items, type(None) in args


def _coerce_tuple(method: str, key: str, value: Any, items: tuple[type, ...], optional: bool) -> Any:
    """``value`` (a YAML list) as a tuple of exactly ``len(items)`` values of their types."""
    if value is None and optional:
        return None
    if not isinstance(value, list | tuple) or len(value) != len(items):
        names = ", ".join(_WANT[t] for t in items)
        raise GGNError(f"method '{method}': --opt {key}={value!r}: expected a list of {len(items)} values "
                       f"({names}, e.g. {key}=[{','.join(['...'] * len(items))}])")
    return tuple(_coerce(method, f"{key}[{i}]", v, (t,)) for i, (v, t) in enumerate(zip(value, items, strict=True)))


_WANT = {bool: "true/false", int: "an integer", float: "a number", str: "a string", type(None): "null"}


def _coerce(method: str, key: str, value: Any, types: tuple[type, ...]) -> Any:
    """``value`` (as parsed from ``--opt key=value``) as one of ``types``, or a clear error.
    A number must be finite: YAML reads ``.nan`` and ``.inf``, and no option means them."""
    if isinstance(value, float) and (int in types or float in types):
        FINITE.check(f"method '{method}': --opt {key}", value)
    if value is None and type(None) in types:
        return None
    if isinstance(value, bool):
        if bool in types:
            return value
    elif isinstance(value, int) and (int in types or float in types):
        return value if int in types else float(value)
    elif isinstance(value, float) and float in types:
        return value
    elif isinstance(value, float) and int in types and value.is_integer():
        return int(value)
    elif str in types and isinstance(value, str | int | float):
        return str(value)
    want = " or ".join(_WANT[t] for t in types)
    raise GGNError(f"method '{method}': --opt {key}={value!r}: expected {want}")


def check_options(method: str, factory: Callable[..., Any], options: dict[str, Any]) -> dict[str, Any]:
    """Refuse an ``--opt`` the method does not take (a typo would silently change nothing but
    the run id) and one of the wrong type or size (a ``tuple[float, float]`` option takes
    exactly two numbers); returns the options with numbers as declared (``standoff=1`` -> 1.0
    for a float option, a list as a tuple)."""
    named, takes_any, hints = _parameters(factory)
    out = {}
    for key, value in options.items():
        parameter = named.get(key)
        if parameter is None:
            if takes_any:
                out[key] = value
                continue
            known = sorted(named)
            close = difflib.get_close_matches(key, known, n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise GGNError(f"method '{method}': unknown option '{key}'{hint} "
                           f"(it takes: {', '.join(known) if known else 'no options'})")
        fixed = _fixed_tuple(hints.get(key))
        if fixed is not None:
            out[key] = _coerce_tuple(method, key, value, *fixed)
            continue
        types = _expected_types(parameter, hints.get(key))
        out[key] = value if types is None else _coerce(method, key, value, types)
    return out

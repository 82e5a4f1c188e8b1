"""The ``ggn-bench train <method>`` options every learned method shares, declared once.

:func:`train_options` gives a method's command the shared options (their defaults read from the
method's :class:`~ggn_bench.training.config.RunConfig`) in front of its own, and hands the
command their values as one :class:`TrainOptions`. Torch-free, so that listing the ``train``
group loads no model.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import typer

from ggn_bench.ranges import COUNT, SEED, STEPS, Range, number_option
from ggn_bench.training.config import BUDGETS, MAX_MINUTES, RunConfig


@dataclass(frozen=True)
class TrainOptions:
    """The shared options' values: run settings by field name, and whether to resume."""

    settings: dict[str, Any]
    resume: bool


@dataclass(frozen=True)
class Shared:
    """One shared option: its field, type, help, and a default when the config has no field."""

    name: str
    type: Any
    help: str
    default: Any = None
    range: Range | None = None  # a number's (ggn_bench.ranges), checked as the command line is parsed


SHARED = (
    Shared("data", list[str] | None, "Grasp dataset folder or results run (repeatable)."),
    Shared("hands", str, "Comma list of training hands."),
    Shared("out", Path, "Run folder (model.pt, log_summary.json; without --state-dir also last.pt, best.pt, "
                        "log.jsonl)."),
    Shared("state_dir", Path | None, "Keep the resumable state (last.pt, best.pt, config.json, data.json, "
                                     "log.jsonl) in this folder, to be committed; a run given one continues "
                                     "from it (docs/training.md)."),
    Shared("steps", int, "Total optimiser steps.", range=STEPS),
    Shared("budget", str, f"Network size: {' or '.join(BUDGETS)} (cpu: reduced, deviations recorded; full: upstream)."),
    Shared("val_objects", int, "Hold out this many objects: held-out loss at every checkpoint, best model in best.pt.",
           range=STEPS),
    Shared("seed", int, "", range=SEED),
    Shared("max_minutes", float | None, "Stop and save after this long.", range=MAX_MINUTES),
    Shared("threads", int, "CPU threads.", range=COUNT),
    Shared("checkpoint_every", int, "Steps between checkpoints.", range=COUNT),
    Shared("log_every", int, "Steps per log record.", range=COUNT),
    Shared("init_from", Path | None, "Warm start from this checkpoint's weights (same model config; fresh "
                                     "optimiser and schedule)."),
    Shared("resume", bool, "Continue from last.pt (in OUT, or in --state-dir).", default=False),
)


def _option(spec: Shared, defaults: RunConfig, help_text: str, callback: Callable | None) -> inspect.Parameter:
    default = getattr(defaults, spec.name, spec.default)
    if spec.name == "hands":
        default = ",".join(default)
    elif spec.name == "out":
        default = Path(default)
    elif spec.name == "data":
        default = None
    flag = "--" + spec.name.replace("_", "-")
    option = (typer.Option(flag, help=help_text, callback=callback) if spec.range is None
              else number_option(flag, range=spec.range, help=help_text))
    return inspect.Parameter(spec.name, inspect.Parameter.KEYWORD_ONLY, default=default,
                             annotation=Annotated[spec.type, option])


def budget_callback(aliases: dict[str, str]) -> Callable[[str], str]:
    """Map a deprecated budget name to its name now, with one line on stderr saying so."""
    def callback(value: str) -> str:
        if value in aliases:
            from rich.console import Console

            Console(stderr=True, highlight=False).print(
                f"warning: --budget {value} is deprecated; it is --budget {aliases[value]} now")
            return aliases[value]
        return value
    return callback


def train_options(defaults: RunConfig, omit: Iterable[str] = (), help: dict[str, str] | None = None):
    """Decorate ``command(opts: TrainOptions, **own_options)`` into a typer command that takes the
    shared options as well; ``omit`` leaves some out, ``help`` rewords some for this method."""
    omit, help = set(omit), help or {}

    def wrap(func: Callable[..., Any]) -> Callable[..., Any]:
        own = list(inspect.signature(func, eval_str=True).parameters.values())[1:]
        callbacks = {"budget": budget_callback(type(defaults).budget_aliases)}
        shared = [_option(s, defaults, help.get(s.name, s.help), callbacks.get(s.name))
                  for s in SHARED if s.name not in omit]
        names = [p.name for p in shared]

        @functools.wraps(func)
        def command(**values: Any) -> Any:
            settings = {k: values.pop(k) for k in names}
            return func(TrainOptions(settings, bool(settings.pop("resume", False))), **values)

        params = [p.replace(kind=inspect.Parameter.KEYWORD_ONLY) for p in [*shared, *own]]
        command.__signature__ = inspect.Signature(params)
        command.__annotations__ = {p.name: p.annotation for p in params}
        del command.__wrapped__  # typer must see the signature above, not the function's
        return command

    return wrap

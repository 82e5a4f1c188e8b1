"""Number ranges: the one check of every numeric setting, on the command line and in configs.

A :class:`Range` says which numbers a setting takes. NaN and the infinities are in none: a NaN
compares false with everything, so a bare ``x >= 0`` lets it through (``--lr nan`` trained to
NaN weights, ``--max-penetration-mm nan`` failed every trial), and an infinite rate, distance
or count is a typo, not a wish. :func:`number_option` declares a typer option with its range:
the value is checked while the command line is parsed, before any work, and the message
names the option, the range and the value (``--workers must be an integer >= 1, got 0``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import typer

from ggn_bench.errors import GGNError


@dataclass(frozen=True)
class Range:
    """Finite numbers from ``low`` to ``high`` (either may be open or absent); ``unit`` is
    named in messages and help (``millimetres``)."""

    low: float | None = None
    high: float | None = None
    low_open: bool = False  # ``low`` itself excluded
    high_open: bool = False
    unit: str = ""

    def __contains__(self, value: object) -> bool:
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            return False
        if self.low is not None and (value <= self.low if self.low_open else value < self.low):
            return False
        return self.high is None or (value < self.high if self.high_open else value <= self.high)

    def bounds(self) -> str:
        """The condition alone: ``> 0``, ``>= 1``, ``in [0, 1]``; empty for any finite number."""
        lo, hi = self.low, self.high
        if lo is not None and hi is not None:
            return f"in {'(' if self.low_open else '['}{_num(lo)}, {_num(hi)}{')' if self.high_open else ']'}"
        if lo is not None:
            return f"{'>' if self.low_open else '>='} {_num(lo)}"
        if hi is not None:
            return f"{'<' if self.high_open else '<='} {_num(hi)}"
        return ""

    def describe(self, integer: bool = False) -> str:
        """``a number > 0``, ``an integer >= 1``, ``a positive number``, ``a finite number``."""
        if self.low == 0 and self.low_open and self.high is None:
            text = "a positive number"
        else:
            bounds = self.bounds()
            text = f"{'an integer' if integer else 'a number'} {bounds}" if bounds else (
                "an integer" if integer else "a finite number")
        return f"{text} ({self.unit})" if self.unit else text

    def check(self, name: str, value: Any) -> Any:
        """``value`` when it is in the range (``None``: unset, passes); else a GGNError naming
        ``name``, the range and the value."""
        if value is None or value in self:
            return value
        integer = isinstance(value, int) and not isinstance(value, bool)
        raise GGNError(f"{name} must be {self.describe(integer)}, got {_num(value)}")


def _num(x: Any) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


# ranges several settings share
FINITE = Range()  # any number but NaN and the infinities
COUNT = Range(1)  # workers, grasps, batches, steps of a sampler: at least one
STEPS = Range(0)  # optimiser steps, rounds that may be none
SEED = Range(0, 2**32 - 1)  # what every generator (numpy, torch, random) takes as a seed
POSITIVE = Range(0, low_open=True)
FRACTION = Range(0, 1)


def number_option(*flags: str, range: Range, help: str = "", **options: Any) -> Any:
    """A typer option (``Annotated[int, number_option("--workers", "-j", range=COUNT)]``)
    whose value must lie in ``range``, checked as the command line is parsed; the range is
    added to its help."""
    def check(value: Any) -> Any:
        if isinstance(value, list | tuple):
            return type(value)(range.check(flags[0], v) for v in value)
        return range.check(flags[0], value)

    shown = ", ".join(part for part in (range.bounds(), range.unit) if part) or "finite"
    return typer.Option(*flags, help=f"{help} [{shown}]".strip(), callback=check, **options)

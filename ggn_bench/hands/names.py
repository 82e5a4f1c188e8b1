"""Hand names: the paper's base hands and order, and the variant grammar.

A variant name is a hand name plus suffixes, always in this order (docs/hands.md, "Variant
families")::

    <hand>[_s<x>][_f<k>l<x>...][_lock_f<k>[_f<j>...]][_wo_f<k>[d][_f<j>[d]...]]

``_s1.2`` scales the whole hand, ``_f2l1.3`` finger F2's links, ``_lock_f3`` fixes F3's joints
at the open hand, ``_wo_f2`` removes F2 and ``_wo_f2d`` only its distal link. One place for
these facts, free of torch and trimesh, so that the report can order, pair and name hands
without loading any.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, replace
from decimal import Decimal

from ggn_bench.errors import HandError

PAPER_ORDER = ("barrett", "allegro", "shadow", "leap")  # the paper's tables, left to right
TRAINING_HANDS = ("barrett", "allegro", "shadow")  # the paper trains on these; LEAP is held out

SCALE_MIN, SCALE_MAX, SCALE_DECIMALS = Decimal("0.5"), Decimal("2"), 2
GRAMMAR = "<hand>[_s<x>][_f<k>l<x>...][_lock_f<k>...][_wo_f<k>[d]...]"
_X = r"\d+(?:\.\d+)?"
NAME_RE = re.compile(
    rf"^(?P<base>.+?)"
    rf"(?:_s(?P<scale>{_X}))?"
    rf"(?P<lengths>(?:_f\d+l{_X})*)"
    r"(?:_lock_(?P<lock>f\d+(?:_f\d+)*))?"
    r"(?:_wo_(?P<wo>f\d+d?(?:_f\d+d?)*))?$",
    re.IGNORECASE,
)
_LENGTH_RE = re.compile(rf"_f(\d+)l({_X})", re.IGNORECASE)

# Variant families: each base hand's registered members (suffixes), expanded by ``--hand
# <family>`` and ``--hand variants``; the single-finger removals stay the spec's ``ablations``.
FAMILIES = ("two-finger", "scaled", "finger-scaled", "distal", "locked")
_MEMBERS = ("wo_f1_f2", "s0.8", "s1.2", "f2l1.3", "wo_f2d", "lock_f3")
FAMILY_MEMBERS: dict[str, tuple[str, ...]] = {"allegro": _MEMBERS, "shadow": _MEMBERS, "leap": _MEMBERS}


@dataclass(frozen=True)
class HandName:
    """A hand name taken apart: the base hand and what each family changes (fingers by number)."""

    base: str
    scale: str | None = None  # whole hand, canonical decimal text ("1.2")
    lengths: tuple[tuple[int, str], ...] = ()  # (finger number, scale text), by finger
    locked: tuple[int, ...] = ()
    distal: tuple[int, ...] = ()  # fingers whose distal link is removed
    removed: tuple[int, ...] = ()  # fingers removed whole

    @property
    def name(self) -> str:
        """The one spelling of this hand: suffixes in grammar order, fingers by number."""
        out = self.base + (f"_s{self.scale}" if self.scale else "")
        out += "".join(f"_f{k}l{x}" for k, x in self.lengths)
        out += f"_lock_{'_'.join(f'f{k}' for k in self.locked)}" if self.locked else ""
        wo = sorted([(k, "") for k in self.removed] + [(k, "d") for k in self.distal])
        return out + (f"_wo_{'_'.join(f'f{k}{d}' for k, d in wo)}" if wo else "")

    @property
    def is_variant(self) -> bool:
        return bool(self.scale or self.lengths or self.locked or self.distal or self.removed)

    @property
    def family(self) -> str | None:
        """``ablation`` (one finger removed), ``two-finger``, ``finger-removal`` (more),
        ``scaled``, ``finger-scaled``, ``distal``, ``locked``, ``composed`` (several of
        these), or None for a base hand."""
        used = [f for f, on in (("removal", self.removed), ("scaled", self.scale),
                                ("finger-scaled", self.lengths), ("distal", self.distal),
                                ("locked", self.locked)) if on]
        if not used:
            return None
        if len(used) > 1:
            return "composed"
        if used[0] == "removal":
            return {1: "ablation", 2: "two-finger"}.get(len(self.removed), "finger-removal")
        return used[0]

    def steps(self) -> list[tuple[str, object, HandName]]:
        """How the hand is made, in grammar order: (family, argument, hand after the step).
        Every intermediate hand is itself a valid, canonical name."""
        out: list[tuple[str, object, HandName]] = []
        cur = HandName(self.base)
        if self.scale:
            cur = replace(cur, scale=self.scale)
            out.append(("scaled", Decimal(self.scale), cur))
        for k, x in self.lengths:
            cur = replace(cur, lengths=(*cur.lengths, (k, x)))
            out.append(("finger-scaled", (k, Decimal(x)), cur))
        if self.locked:
            cur = replace(cur, locked=self.locked)
            out.append(("locked", self.locked, cur))
        if self.distal:
            cur = replace(cur, distal=self.distal)
            out.append(("distal", self.distal, cur))
        if self.removed:
            cur = replace(cur, removed=self.removed)
            out.append(("removal", self.removed, cur))
        return out

    def check(self, name: str | None = None) -> None:
        """Values the grammar admits but the benchmark does not: a scale outside 0.5..2 or with
        more than 2 decimals, a finger named twice in one family, a removed finger also
        changed otherwise. Each a one-line :class:`HandError` naming the hand."""
        where = f"hand '{name or self.name}'"
        scales = [("scale", self.scale)] if self.scale else []
        scales += [(f"F{k} length scale", x) for k, x in self.lengths]
        for label, text in scales:
            check_scale(text, f"{where}: {label}")
        ks = [k for k, _ in self.lengths]
        if len(set(ks)) != len(ks):
            raise HandError(f"{where}: a finger has two length scales; give each finger one _f<k>l<x>")
        gone = set(self.removed)
        for label, fingers in (("scaled", ks), ("locked", self.locked),
                               ("shortened (distal link removed)", self.distal)):
            both = sorted(gone & set(fingers))
            if both:
                raise HandError(f"{where}: finger F{both[0]} is removed (_wo_f{both[0]}) and also {label}; "
                                "a removed finger cannot be changed")


def format_scale(text: str) -> str:
    """``1.20`` -> ``1.2``, ``2.0`` -> ``2``: one spelling per scale."""
    return format(Decimal(text).normalize(), "f")


def check_scale(text: str, where: str) -> Decimal:
    """The scale as a Decimal, or a HandError: 0.5..2 with at most 2 decimals, and not 1."""
    x = Decimal(text)
    decimals = max(0, -int(x.normalize().as_tuple().exponent))
    if not SCALE_MIN <= x <= SCALE_MAX or decimals > SCALE_DECIMALS:
        raise HandError(f"{where} {text} is not allowed: scales are {SCALE_MIN} to {SCALE_MAX} with at most "
                        f"{SCALE_DECIMALS} decimals (docs/hands.md, 'Variant families')")
    if x == 1:
        raise HandError(f"{where} 1 leaves the hand as it is: use the hand's own name")
    return x


def _fingers(text: str | None) -> list[str]:
    return [t.lower() for t in text.split("_")] if text else []


def parse_hand_name(hand: str) -> HandName:
    """Take a name apart by the grammar (lenient: values are checked by :meth:`HandName.check`).
    A name without variant suffixes is a base hand: ``HandName(hand)``."""
    m = NAME_RE.match(hand)
    if m is None:  # the empty name
        return HandName(hand)
    lengths = tuple(sorted((int(k), format_scale(x)) for k, x in _LENGTH_RE.findall(m["lengths"] or "")))
    wo = _fingers(m["wo"])
    return HandName(
        base=m["base"],
        scale=format_scale(m["scale"]) if m["scale"] else None,
        lengths=lengths,
        locked=tuple(sorted({int(t[1:]) for t in _fingers(m["lock"])})),
        distal=tuple(sorted({int(t[1:-1]) for t in wo if t.endswith("d")})),
        removed=tuple(sorted({int(t[1:]) for t in wo if not t.endswith("d")})),
    )


def variant_name(base: str, finger_ids: Sequence[str]) -> str:
    """``allegro`` without F2 and F1 -> ``allegro_wo_f1_f2`` (one spelling per finger set)."""
    ids = sorted({f.lower() for f in finger_ids}, key=lambda s: (len(s), s))
    return f"{base}_wo_{'_'.join(ids)}"


def parse_variant(hand: str) -> tuple[str, tuple[str, ...]] | None:
    """``allegro_wo_f1_f2`` -> (``allegro``, (``F1``, ``F2``)); ``None`` for a hand that is no
    finger-removal variant (a base hand, or one of the other families)."""
    p = parse_hand_name(hand)
    if p.family not in ("ablation", "two-finger", "finger-removal"):
        return None
    return p.base, tuple(f"F{k}" for k in p.removed)


def base_hand(hand: str) -> str:
    """``allegro_wo_f2``, ``allegro_s1.2``, ... -> ``allegro``; a base hand is its own base."""
    return parse_hand_name(hand).base


def is_variant(hand: str) -> bool:
    """Any generated variant (finger removal or another family)."""
    return parse_hand_name(hand).is_variant


def variant_family(hand: str) -> str | None:
    """The family of a variant name (see :attr:`HandName.family`); None for a base hand."""
    return parse_hand_name(hand).family


def family_members(base: str, family: str | None = None) -> list[str]:
    """A base hand's registered variant-family members (of one family, or all), in sort order."""
    names = [f"{base}_{s}" for s in FAMILY_MEMBERS.get(base, ())]
    return sorted((n for n in names if family is None or variant_family(n) == family), key=hand_sort_key)


_FAMILY_RANK = {None: 0, "ablation": 1, "two-finger": 1, "finger-removal": 1, "scaled": 2,
                "finger-scaled": 3, "distal": 4, "locked": 5, "composed": 6}


def hand_sort_key(hand: str) -> tuple[int, str, int, tuple[float, ...], str]:
    """Paper order (barrett, allegro, shadow, leap, then others by name); each base first, then
    its finger removals (fewer fingers first, then by finger number), then the other families
    in a fixed order (scaled, finger-scaled, distal, locked, composed), each by its values."""
    p = parse_hand_name(hand)
    rank = PAPER_ORDER.index(p.base) if p.base in PAPER_ORDER else len(PAPER_ORDER)
    detail: tuple[float, ...] = {
        None: (), "scaled": (float(p.scale or 0),),
        "finger-scaled": tuple(v for k, x in p.lengths for v in (k, float(x))),
        "distal": p.distal, "locked": p.locked, "composed": (),
    }.get(p.family, (len(p.removed), *p.removed))
    return (rank, p.base, _FAMILY_RANK[p.family], detail, hand)


def variant_label(hand: str, with_base: bool = True) -> str:
    """A short account of a variant for tables: ``allegro scaled x1.2``, ``allegro without F2``
    (without the base hand's name: ``scaled x1.2``)."""
    p = parse_hand_name(hand)
    parts = [f"scaled x{p.scale}"] if p.scale else []
    parts += [f"F{k} x{x}" for k, x in p.lengths]
    parts += [f"F{k} locked open" for k in p.locked]
    parts += [f"F{k} without distal link" for k in p.distal]
    parts += [f"without {' '.join(f'F{k}' for k in p.removed)}"] if p.removed else []
    if not parts:
        return hand
    return f"{p.base} {', '.join(parts)}" if with_base else ", ".join(parts)

"""Hand names: the paper's base hands and order, and finger-removal variants ``<hand>_wo_f<k>``.

One place for these facts, free of torch and trimesh, so that the report can order and name
hands without loading any.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

PAPER_ORDER = ("barrett", "allegro", "shadow", "leap")  # the paper's tables, left to right
TRAINING_HANDS = ("barrett", "allegro", "shadow")  # the paper trains on these; LEAP is held out
VARIANT_RE = re.compile(r"^(?P<base>.+?)_wo_(?P<fingers>f\d+(?:_f\d+)*)$", re.IGNORECASE)


def variant_name(base: str, finger_ids: Sequence[str]) -> str:
    """``allegro`` without F2 and F1 -> ``allegro_wo_f1_f2`` (one spelling per finger set)."""
    ids = sorted({f.lower() for f in finger_ids}, key=lambda s: (len(s), s))
    return f"{base}_wo_{'_'.join(ids)}"


def parse_variant(hand: str) -> tuple[str, tuple[str, ...]] | None:
    """``allegro_wo_f1_f2`` -> (``allegro``, (``F1``, ``F2``)); ``None`` for a hand that is no variant."""
    m = VARIANT_RE.match(hand)
    return (m["base"], tuple(f.upper() for f in m["fingers"].split("_"))) if m else None


def base_hand(hand: str) -> str:
    """``allegro_wo_f2`` -> ``allegro``; a base hand is its own base."""
    parsed = parse_variant(hand)
    return parsed[0] if parsed else hand


def is_variant(hand: str) -> bool:
    return parse_variant(hand) is not None


def hand_sort_key(hand: str) -> tuple[int, str, int, tuple[int, ...], str]:
    """Paper order (barrett, allegro, shadow, leap, then others by name); each base before its
    variants, fewer fingers removed first, then by finger number."""
    parsed = parse_variant(hand)
    base, removed = parsed if parsed else (hand, ())
    rank = PAPER_ORDER.index(base) if base in PAPER_ORDER else len(PAPER_ORDER)
    return (rank, base, len(removed), tuple(int(f[1:]) for f in removed), hand)

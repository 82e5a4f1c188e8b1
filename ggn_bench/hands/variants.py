"""Any variant name -> its URDF and spec, made step by step and checked before use.

A name is taken apart by :mod:`ggn_bench.hands.names`; each step of it (scale, finger scale,
lock, distal removal, finger removal, in that order) is a hand of its own, written to
``<root>/<its name>/`` from the previous one. A step already on disk is used when it was made
from the same parent (the spec's ``base_hash`` is the parent's content hash) and its URDF is
there; otherwise it is made again, byte for byte the same for the same parent.
"""

from __future__ import annotations

from pathlib import Path

from ggn_bench.errors import GGNError, HandError
from ggn_bench.hands.ablate import ablate_hand
from ggn_bench.hands.derive import Target
from ggn_bench.hands.distal import remove_distal
from ggn_bench.hands.lock import lock_fingers
from ggn_bench.hands.names import GRAMMAR, HandName
from ggn_bench.hands.scale import scale_hand
from ggn_bench.hands.spec import SPEC_FILENAME, HandSpec, load_spec


def _finger_ids(base: HandSpec, parsed: HandName, requested: str) -> None:
    """Every finger a name mentions exists on the base hand (before anything is written)."""
    numbers = [k for k, _ in parsed.lengths] + [*parsed.locked, *parsed.distal, *parsed.removed]
    for k in numbers:
        try:
            base.finger(f"F{k}")
        except HandError as exc:
            raise HandError(f"hand '{requested}': {exc}") from None


def up_to_date(spec_file: Path, parent: HandSpec) -> HandSpec | None:
    """The variant on disk, if it was made from this parent and its URDF is there."""
    if not spec_file.is_file():
        return None
    try:
        existing = load_spec(spec_file)
    except GGNError:
        return None  # unreadable: made again
    if existing.base_hash == parent.content_hash() and Path(existing.urdf).is_file():
        return existing
    return None


def make_step(parent: HandSpec, family: str, arg: object, target: Target) -> HandSpec:
    """One step of a variant name, written to ``target``."""
    if family == "scaled":
        return scale_hand(parent, arg, target)
    if family == "finger-scaled":
        k, s = arg
        return scale_hand(parent, s, target, finger=f"F{k}")
    if family == "locked":
        return lock_fingers(parent, [f"F{k}" for k in arg], target)
    if family == "distal":
        return remove_distal(parent, [f"F{k}" for k in arg], target)
    if family == "removal":
        return ablate_hand(parent, [f"F{k}" for k in arg], target.root, name=target.name)
    raise HandError(f"hand '{target.name}': unknown variant step '{family}'; names are {GRAMMAR}")


def derive_variant(base: HandSpec, parsed: HandName, root: Path, requested: str | None = None) -> HandSpec:
    """The spec of variant ``parsed`` of ``base``, generating (or reusing) every step under ``root``."""
    requested = requested or parsed.name
    parsed.check(requested)
    _finger_ids(base, parsed, requested)
    spec = base
    for family, arg, hand in parsed.steps():
        target = Target(parent=spec, name=hand.name, root=Path(root))
        spec = up_to_date(target.out_dir / SPEC_FILENAME, spec) or make_step(spec, family, arg, target)
    return spec

"""Hand names -> specs and models, in one place for every consumer.

Names resolve in this order: a base hand shipped in ``hands/<name>/spec.yaml``, a hand the
user registered (``ggn-bench hands add``), or a variant of either (finger removal
``<hand>_wo_f<k>[_f<j>]`` and the other families of :mod:`ggn_bench.hands.names`), generated on
first use and regenerated when its base changes. With a hand source
(``--hand-source PATH`` or ``GGN_HAND_SOURCE``), base hands are built from the literature's
reference URDFs found there instead of the shipped descriptions.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from ggn_bench import paths
from ggn_bench.errors import GGNError, HandError, warn_once
from ggn_bench.hands.model import HandModel
from ggn_bench.hands.names import (
    FAMILIES,
    GRAMMAR,
    HandName,
    family_members,
    hand_sort_key,
    is_variant,
    parse_hand_name,
    variant_name,
)
from ggn_bench.hands.spec import SPEC_FILENAME, HandSpec, load_spec
from ggn_bench.hands.urdf import read_urdf_tree, rewrite_urdf
from ggn_bench.hands.variants import derive_variant

GROUPS = ("all", "base", "ablations", "user", "variants", *FAMILIES)


@dataclass(frozen=True)
class HandEntry:
    """One registered hand name and where it comes from."""

    name: str
    kind: str  # "base" | "user" | "ablation" | "variant"
    base: str | None = None
    removed: tuple[str, ...] = ()
    family: str | None = None  # of a "variant": scaled, finger-scaled, distal, locked, two-finger
    error: str | None = None  # why this hand cannot be loaded (a broken spec); None if it can


def _spec_dirs(folder: Path) -> dict[str, Path]:
    if not folder.is_dir():
        return {}
    return {p.parent.name: p for p in sorted(folder.glob(f"*/{SPEC_FILENAME}"))}


def base_spec_paths() -> dict[str, Path]:
    """Shipped base hands (``hands/<name>/spec.yaml``; ``hands/generated`` excluded)."""
    return {k: v for k, v in _spec_dirs(paths.hands_dir()).items() if k != "generated"}


def user_spec_paths() -> dict[str, Path]:
    return _spec_dirs(paths.user_hands_dir())


def hand_source_from_env() -> Path | None:
    env = os.environ.get("GGN_HAND_SOURCE")
    return Path(env).expanduser() if env else None


def registered_hands(warn: bool = True, families: bool = False) -> list[HandEntry]:
    """Base and user hands, then each base hand's registered ablations, in a stable order; with
    ``families``, then the variant-family members of each base hand (``names.FAMILY_MEMBERS``).

    A user hand whose spec cannot be read is still listed, with ``error`` set (and, with
    ``warn``, one line on stderr naming its file), so that one broken user hand does not hide
    the others."""
    entries = [HandEntry(n, "base") for n in base_spec_paths()]
    entries += [HandEntry(n, "user") for n in user_spec_paths() if n not in base_spec_paths()]
    out: list[HandEntry] = []
    variants: list[HandEntry] = []
    for e in entries:
        try:
            spec = _load_named_spec(e.name, None)
            found = [spec.finger(fid) for fid in spec.ablations]
        except GGNError as exc:
            if e.kind != "user":
                raise  # a shipped hand: the installation is broken, say so
            out.append(dataclasses.replace(e, error=str(exc)))
            if warn:
                warn_once(f"hand '{e.name}' skipped: {exc}")
            continue
        out.append(e)
        variants += [HandEntry(variant_name(e.name, [f.id]), "ablation", e.name, (f.id,)) for f in found]
    members = []
    if families:
        for e in out:
            if e.kind == "base" and e.error is None:
                members += [HandEntry(n, "variant", e.name, tuple(f"F{k}" for k in parse_hand_name(n).removed),
                                      family=parse_hand_name(n).family) for n in family_members(e.name)]
    return out + variants + sorted(members, key=lambda e: hand_sort_key(e.name))


def hand_names(group: str = "all") -> list[str]:
    """Expand a group (``base``, ``ablations``, ``user``, ``all``; ``variants`` or one family:
    ``scaled``, ``finger-scaled``, ``distal``, ``locked``, ``two-finger``) or a comma list into
    hand names. ``all`` is base, user and ablation hands, as it has always been; the families
    are asked for by name. A comma list may mix names and groups (``base,variants``), each
    hand once, in the order given. Groups leave out user hands whose spec cannot be read (with a
    warning naming the file); a hand named explicitly is checked and its error raised."""
    if "," in group:
        items = [n.strip() for n in group.split(",") if n.strip()]
        return list(dict.fromkeys(h for item in items for h in hand_names(item)))
    group = group.strip()
    if not group:
        return []  # the caller says what an empty selection means (``run``: an error naming --hand)
    kinds = {"all": ("base", "user", "ablation"), "base": ("base",), "ablations": ("ablation",), "user": ("user",)}
    if group in kinds:
        return [e.name for e in registered_hands() if e.error is None and e.kind in kinds[group]]
    if group in GROUPS:  # variants, or one family
        return [e.name for e in registered_hands(families=True)
                if e.error is None and e.kind == "variant" and group in ("variants", e.family)]
    get_spec(group)  # raises a clear error for an unknown name
    return [group]


def _load_named_spec(name: str, hand_source: Path | None) -> HandSpec:
    bases, users = base_spec_paths(), user_spec_paths()
    if name in bases:
        spec = load_spec(bases[name])
        return _from_reference(spec, hand_source) if hand_source else spec
    if name in users:
        return load_spec(users[name])
    known = ", ".join([*bases, *users])
    near = sorted((k for k in [*bases, *users] if name.lower().startswith(k.lower() + "_")), key=len)
    hint = (f"; '{name[len(near[-1]):]}' is no variant suffix of '{near[-1]}' (variant names are {GRAMMAR}, "
            "suffixes in that order; docs/hands.md)") if near else ""
    raise HandError(
        f"unknown hand '{name}'{hint}; known hands: {known} (and their variants, {GRAMMAR}); "
        "see `ggn-bench hands list --all`"
    )


def _from_reference(spec: HandSpec, hand_source: Path) -> HandSpec:
    """The same hand built from the literature's URDF in ``hand_source`` (meshes and all)."""
    if spec.reference is None:
        raise HandError(f"hand '{spec.name}' names no reference model to take from {hand_source}")
    src = (Path(hand_source) / spec.reference.urdf).resolve()
    if not src.is_file():
        raise HandError(f"{src}: reference URDF for hand '{spec.name}' not found in --hand-source {hand_source}")
    dst = _source_root(hand_source) / spec.name / f"{spec.name}.urdf"
    tree = read_urdf_tree(src)
    rewrite_urdf(tree, dst, root_link=spec.reference.root_link,
                 header=f"pruned copy of {src.name} for ggn-bench hand '{spec.name}'")
    return spec.replace(urdf=dst.resolve(), source=f"reference model {src}")


def _source_root(hand_source: Path) -> Path:
    """Generated files for hands built from a hand source, one folder per source."""
    tag = hashlib.sha256(str(Path(hand_source).resolve()).encode()).hexdigest()[:10]
    return paths.generated_hands_dir() / f"source-{tag}"


def get_spec(name: str, hand_source: Path | None = None) -> HandSpec:
    """The spec for any hand name, generating variants on first use (each step checked against
    the hand it was made from, and made again when that changed)."""
    hand_source = hand_source or hand_source_from_env()
    parsed = parse_hand_name(name)
    if parsed.is_variant and name not in base_spec_paths() and name not in user_spec_paths():
        _check_suffix_order(name, parsed)
        base = _load_named_spec(parsed.base, hand_source)
        root = _source_root(hand_source) if hand_source else paths.generated_hands_dir()
        return derive_variant(base, parsed, root, name)
    return _load_named_spec(name, hand_source)


def _check_suffix_order(name: str, parsed: HandName) -> None:
    """``allegro_wo_f2_s1.2``: the grammar reads base ``allegro_wo_f2``; say that the suffixes are
    out of order, and give the one spelling where there is one."""
    inner = parse_hand_name(parsed.base)
    known = {*base_spec_paths(), *user_spec_paths()}
    if parsed.base in known or not inner.is_variant or inner.base not in known:
        return
    fields = ("scale", "lengths", "locked", "distal", "removed")
    clash = [f for f in fields if getattr(inner, f) and getattr(parsed, f)]
    hint = ""
    if not clash:
        merged = HandName(inner.base, **{f: getattr(inner, f) or getattr(parsed, f) for f in fields})
        hint = f": write '{merged.name}'"
    raise HandError(f"hand '{name}': variant suffixes out of order (they go {GRAMMAR}){hint}")


@lru_cache(maxsize=64)
def _load_hand_cached(name: str, hand_source: str | None, key: str) -> HandModel:
    return HandModel(get_spec(name, Path(hand_source) if hand_source else None))


def load_hand(name: str, hand_source: Path | None = None) -> HandModel:
    """A HandModel by name (cached per process; rebuilt when the spec or URDF changes)."""
    hand_source = hand_source or hand_source_from_env()
    spec = get_spec(name, hand_source)
    return _load_hand_cached(name, str(hand_source) if hand_source else None, spec.content_hash())


def register_user_hand(name: str, urdf: Path, spec_file: Path | None = None, force: bool = False) -> HandSpec:
    """Register a user's URDF under ``name`` (a spec file gives palm frame, fingers, ...).

    An existing user hand of that name is replaced only with ``force``: runs made with it would
    otherwise silently mean another hand."""
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_\-]*", name) or is_variant(name):
        raise HandError(f"invalid hand name '{name}': use letters, digits, '-' and '_' (and no variant "
                        f"suffix: {GRAMMAR})")
    if name in base_spec_paths():
        raise HandError(f"'{name}' is a built-in hand; choose another name")
    existing = user_spec_paths().get(name)
    if existing is not None and not force:
        raise HandError(f"{existing}: a user hand '{name}' is registered already; pass --force to replace it "
                        f"(or `ggn-bench hands remove {name}` first)")
    urdf = Path(urdf).resolve()
    tree = read_urdf_tree(urdf)
    if spec_file is not None:
        spec = load_spec(spec_file).replace(name=name, urdf=urdf)
    else:
        spec = default_spec(name, urdf, tree)
    HandModel(spec)  # validate the spec against the URDF before writing anything
    out = paths.user_hands_dir() / name / SPEC_FILENAME
    spec.replace(spec_path=out).dump(out)
    _load_hand_cached.cache_clear()
    return load_spec(out)


def unregister_user_hand(name: str) -> None:
    path = user_spec_paths().get(name)
    if path is None:
        raise HandError(f"no user-registered hand '{name}'")
    path.unlink()
    path.parent.rmdir() if not any(path.parent.iterdir()) else None


def finger_names(links: list[str]) -> list[str]:
    """The names of fingers F1..Fn that start at ``links``: each its link's name, unless that
    is (ignoring case, as ``--remove`` does) another finger's id or an earlier finger's name; then
    ``link_<name>``. Links named ``f0``, ``f1``, ... are common, and ``f1`` naming F2 would
    make ``--remove f1`` mean two fingers (the spec refuses it)."""
    ids = [f"f{i + 1}" for i in range(len(links))]
    names: list[str] = []
    for i, link in enumerate(links):
        name = link
        while any(name.lower() == other for j, other in enumerate(ids) if j != i) or \
                name.lower() in (n.lower() for n in names):
            name = f"link_{name}"
        names.append(name)
    return names


def default_spec(name: str, urdf: Path, tree=None) -> HandSpec:
    """A usable spec for a bare URDF: fingers = subtrees of the most-branching link (named as
    :func:`finger_names` says), palm frame = that link's frame. Good enough to run; a spec file
    should refine it."""
    from ggn_bench.hands.spec import FingerSpec

    tree = tree or read_urdf_tree(urdf)
    kids: dict[str, list[str]] = {}
    for child, j in tree.parent_joint.items():
        kids.setdefault(tree.joints[j].find("parent").get("link"), []).append(child)
    hub = max(tree.links, key=lambda lk: (len(kids.get(lk, [])), lk == tree.root_link))
    fingers = []
    children = kids.get(hub, [])
    for i, (child, finger) in enumerate(zip(children, finger_names(children), strict=True)):
        tip = child
        while kids.get(tip):
            tip = kids[tip][0]
        fingers.append(FingerSpec(id=f"F{i + 1}", name=finger, root_joint=tree.parent_joint[child], tip_link=tip))
    return HandSpec(name=name, urdf=urdf, description=f"user hand from {urdf.name}",
                    source=f"user URDF {urdf}", root_link=tree.root_link, fingers=tuple(fingers))

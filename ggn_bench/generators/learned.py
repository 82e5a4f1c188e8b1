"""What every learned generator repeats, in one place: bounded caches keyed by content, one
key rule for hands and objects, and generation at a declared torch thread count.

A learned method (GraspGraphNet, the baselines, a plug-in) derives from
:class:`LearnedGenerator`, implements ``_generate`` and builds its per-hand and per-object
constants through :meth:`LearnedGenerator.cached`, so a long grid over many objects keeps its
memory flat and two objects with the same content share one entry.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any, Generic, TypeVar

import numpy as np

from ggn_bench.generators.base import GeneratorBase, GraspObject, torch_threads
from ggn_bench.generators.grasp import GraspBatch
from ggn_bench.hands.model import HandModel

V = TypeVar("V")

MAX_CACHED_OBJECTS = 64  # per cache: a grid visits objects one after another, so a few suffice


def object_key(obj: GraspObject) -> str:
    """The object's content: its ``asset_hash`` when it has one (a processed asset), else a hash
    of its points and normals, so two objects with the same surface share cache entries."""
    h = getattr(obj, "asset_hash", None)
    if h:
        return str(h)
    digest = hashlib.sha256(np.ascontiguousarray(obj.points, dtype=np.float32).tobytes())
    normals = getattr(obj, "normals", None)
    if normals is not None:
        digest.update(np.ascontiguousarray(normals, dtype=np.float32).tobytes())
    return "pts-" + digest.hexdigest()[:16]


def hand_key(hand: HandModel) -> tuple[str, str]:
    """A hand by name and content hash: an edited hand of the same name is a new entry."""
    return (hand.name, hand.spec.content_hash())


class BoundedCache(Generic[V]):
    """A dict of at most ``limit`` entries that forgets the least recently used first."""

    def __init__(self, limit: int = MAX_CACHED_OBJECTS) -> None:
        if limit < 1:
            raise ValueError(f"a cache holds at least one entry, got limit {limit}")
        self.limit = limit
        self._entries: OrderedDict[Hashable, V] = OrderedDict()

    def get(self, key: Hashable, make: Callable[[], V]) -> V:
        """The entry of ``key``, made by ``make()`` the first time (and after it was forgotten)."""
        if key in self._entries:
            self._entries.move_to_end(key)
            return self._entries[key]
        value = make()
        self._entries[key] = value
        while len(self._entries) > self.limit:
            self._entries.popitem(last=False)
        return value

    def __len__(self) -> int:
        return len(self._entries)

    def __contains__(self, key: object) -> bool:
        return key in self._entries


class LearnedGenerator(GeneratorBase):
    """Base of a learned method: ``generate`` runs ``_generate`` at ``self.threads`` torch threads
    (0: the caller's), without autograd unless ``autograd`` (a search by gradient descent needs
    it); :meth:`cached` keeps the method's constants, :meth:`object_sdf` an object's SDF."""

    threads: int = 1
    autograd: bool = False

    def __init__(self, threads: int = 1) -> None:
        self.threads = int(threads)
        self._caches: dict[str, BoundedCache[Any]] = {}

    def cached(self, cache: str, key: Hashable, make: Callable[[], V], limit: int = MAX_CACHED_OBJECTS) -> V:
        """The value of ``key`` in the named cache (e.g. ``"hand"`` with :func:`hand_key`,
        ``"object"`` with :func:`object_key`), made once by ``make()``."""
        caches = self.__dict__.setdefault("_caches", {})
        if cache not in caches:
            caches[cache] = BoundedCache(limit)
        return caches[cache].get(key, make)

    def object_sdf(self, obj: GraspObject):
        """The object's :class:`~ggn_bench.contact.sdf.SDFQuery` (its grid read from the disk cache
        for an asset with a hash, else computed from its convex parts), cached by content."""
        def make():
            from ggn_bench.contact.sdf import SDFQuery, compute_sdf, load_sdf

            return SDFQuery(load_sdf(obj) if getattr(obj, "asset_hash", None) else compute_sdf(list(obj.convex_parts)))
        return self.cached("sdf", object_key(obj), make)

    def generate(self, hand: HandModel, obj: GraspObject, n: int, seed: int) -> GraspBatch:
        import torch

        with torch_threads(self.threads), torch.set_grad_enabled(self.autograd):
            return self._generate(hand, obj, n, seed)

    def _generate(self, hand: HandModel, obj: GraspObject, n: int, seed: int) -> GraspBatch:
        raise NotImplementedError(f"{type(self).__name__} must implement _generate(hand, obj, n, seed)")

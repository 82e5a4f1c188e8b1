"""The learned-generator base: bounded caches, one content key, the declared thread count."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from ggn_bench.api import BoundedCache, GraspBatch, LearnedGenerator, hand_key, object_key
from ggn_bench.hands import load_hand


def cloud(seed: int, normals: bool = True) -> SimpleNamespace:
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(64, 3))
    return SimpleNamespace(name=f"o{seed}", points=pts, normals=-pts if normals else None)


def test_the_cache_forgets_the_least_recently_used_and_makes_each_entry_once():
    made = []
    cache = BoundedCache(limit=2)
    for key in ("a", "b", "a", "c", "a", "b"):
        cache.get(key, lambda k=key: made.append(k) or k.upper())
    assert made == ["a", "b", "c", "b"], "a stays (used last), b is forgotten when c comes"
    assert len(cache) == 2 and "a" in cache and "b" in cache and "c" not in cache
    with pytest.raises(ValueError):
        BoundedCache(limit=0)


def test_object_keys_follow_content_not_identity():
    a, same, other = cloud(0), cloud(0), cloud(1)
    assert object_key(a) == object_key(same) != object_key(other)
    flipped = SimpleNamespace(name="o0", points=a.points, normals=a.normals * -1)
    assert object_key(flipped) != object_key(a), "normals are content too (DRO-Grasp reads them)"
    assert object_key(SimpleNamespace(asset_hash="abc", points=a.points)) == "abc"
    barrett = load_hand("barrett")
    assert hand_key(barrett) == ("barrett", barrett.spec.content_hash())


class Counting(LearnedGenerator):
    name, version = "counting", "1"

    def __init__(self, threads: int, autograd: bool = False) -> None:
        super().__init__(threads)
        self.autograd = autograd
        self.seen: list[tuple[int, bool]] = []

    def _generate(self, hand, obj, n, seed):
        self.seen.append((torch.get_num_threads(), torch.is_grad_enabled()))
        self.cached("object", object_key(obj), lambda: len(self.seen))
        return GraspBatch(hand.name, np.zeros((n, 7)), np.zeros((n, hand.dof)))


def test_generation_runs_at_the_declared_threads_and_grad_mode_and_restores_the_callers():
    hand, before = load_hand("barrett"), torch.get_num_threads()
    target = 1 if before != 1 else 2
    g = Counting(threads=target)
    g.generate(hand, cloud(0), 2, seed=0)
    searcher = Counting(threads=0, autograd=True)
    with torch.no_grad():
        searcher.generate(hand, cloud(0), 2, seed=0)
    assert g.seen == [(target, False)] and searcher.seen == [(before, True)]
    assert torch.get_num_threads() == before and torch.is_grad_enabled()


def test_the_methods_share_the_base():
    """GraspGraphNet and the three baselines build their caches through it (no copies of the
    cache clearing or the object key left in them)."""
    from baselines.dro_grasp.generator import DROGraspGenerator
    from baselines.gendexgrasp.generator import GenDexGraspGenerator
    from baselines.tro_grasp.generator import TROGraspGenerator
    from ggn_bench.graspgraphnet.generator import GraspGraphNetGenerator

    for cls in (GraspGraphNetGenerator, DROGraspGenerator, TROGraspGenerator, GenDexGraspGenerator):
        assert issubclass(cls, LearnedGenerator), cls
    assert GenDexGraspGenerator.autograd and not GraspGraphNetGenerator.autograd

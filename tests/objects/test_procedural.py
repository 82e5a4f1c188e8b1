"""The embedded procedural sets: valid shapes, identical bytes everywhere, disjoint train/test."""

from __future__ import annotations

import hashlib

import pytest

from ggn_bench.objects import procedural, resolve_object_set
from ggn_bench.objects.manifests import manifests, read_checksums
from ggn_bench.objects.sources import ProceduralSource, resolve_source

PROC40 = resolve_object_set("proc40")


def test_proc40_has_40_named_shapes():
    assert len(PROC40) == 40 == len(set(PROC40))
    assert all(n.startswith("proc40/") for n in PROC40)
    assert {"proc40/mug", "proc40/hammer", "proc40/torus_large", "proc40/blob_0"} <= set(PROC40)


@pytest.mark.parametrize("name", PROC40)
def test_proc40_shape_is_watertight_and_hand_sized(name):
    mesh = resolve_source(name).load()
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    assert 0.03 <= mesh.extents.max() <= 0.20


def test_proc40_bytes_match_shipped_checksums():
    """The same bytes on every machine: the hashes in objects/proc40.sha256 were made elsewhere."""
    expected = read_checksums("proc40")
    assert set(expected) == set(PROC40)
    got = {n: hashlib.sha256(resolve_source(n).read_bytes()).hexdigest() for n in PROC40}
    assert got == expected


def test_generation_is_repeatable_and_canonical():
    a = procedural.generate("mug", {"radius": 0.04, "height": 0.095, "wall": 0.004})
    b = procedural.generate("mug", {"radius": 0.04, "height": 0.095, "wall": 0.004})
    assert procedural.mesh_bytes(a) == procedural.mesh_bytes(b)
    source = resolve_source("proc40/mug")
    assert procedural.mesh_bytes(source.parse(source.read_bytes())) == source.read_bytes()


def test_proc_train_is_disjoint_from_proc40_and_stable():
    train = resolve_object_set("proc-train:60")
    assert resolve_object_set("proc-train:10") == train[:10]
    assert len(resolve_object_set("proc-train")) == 100
    test_hashes = {hashlib.sha256(resolve_source(n).read_bytes()).hexdigest() for n in PROC40}
    test_params = [s for s in manifests()["proc40"].procedural.values()]
    for name in train:
        src = resolve_source(name)
        assert isinstance(src, ProceduralSource)
        assert {"family": src.family, **src.params} not in test_params
        assert hashlib.sha256(src.read_bytes()).hexdigest() not in test_hashes


@pytest.mark.parametrize("family", procedural.train_family_order())
def test_training_parameters_give_valid_shapes(family):
    for index in range(2):
        mesh = procedural.generate(family, procedural.train_params(family, index))
        assert mesh.is_watertight and mesh.volume > 0, (family, index)
        assert 0.03 <= mesh.extents.max() <= 0.20, (family, index, mesh.extents)

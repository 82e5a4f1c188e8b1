"""Mesh files in other units: ``scale`` in the cache key, and size errors that say how to fix them."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from ggn_bench.errors import ObjectError
from ggn_bench.objects import PipelineParams, build_objects, load_object

from .conftest import write_gso_folder


@pytest.fixture
def mm_mesh(tmp_path):
    """A 12 x 6 x 3 cm box written in millimetres (largest extent 120 "m")."""
    path = tmp_path / "part_in_mm.stl"
    trimesh.creation.box(extents=[120.0, 60.0, 30.0]).export(path)
    return path


def _error(name: str, **kwargs) -> str:
    with pytest.raises(ObjectError) as err:
        load_object(name, **kwargs)
    message = str(err.value)
    assert "\n" not in message
    return message


def test_millimetre_mesh_error_gives_the_real_commands(mm_mesh):
    message = _error(str(mm_mesh))
    assert message.startswith(
        f"{mm_mesh.resolve()}: largest extent is 120 m, outside 1 cm to 50 cm"
    )
    assert "millimetres" in message
    assert f"`ggn-bench run ... --objects {mm_mesh.resolve()} --scale 0.001`" in message
    assert f"`ggn-bench objects build --set {mm_mesh.resolve()} --scale 0.001`" in message
    assert "load_object(..., scale=0.001)" in message


def test_centimetre_mesh_gets_a_centimetre_hint(tmp_path):
    path = tmp_path / "crate.stl"
    trimesh.creation.box(extents=[3.0, 1.0, 1.0]).export(path)  # 3 "m": 3 cm in cm
    assert "--scale 0.01`" in _error(str(path))


def test_a_build_with_scale_is_what_a_load_with_the_same_scale_uses(mm_mesh):
    built = build_objects([str(mm_mesh)], PipelineParams.preset("fast", scale=0.001))[0]
    assert built.status == "built"
    stamp = (built.cache_path / "build.json").read_bytes()
    asset = load_object(str(mm_mesh), preset="fast", scale=0.001)
    assert asset.asset_hash == built.asset_hash and asset.cache_path == built.cache_path
    assert (built.cache_path / "build.json").read_bytes() == stamp  # reused, not rebuilt
    assert asset.scale == 0.001 and asset.meta["params"]["validate"]["scale"] == 0.001
    np.testing.assert_allclose(asset.mesh.extents, [0.12, 0.06, 0.03])
    # another scale is another object
    assert load_object(str(mm_mesh), scale=0.0015).asset_hash != asset.asset_hash


def test_an_unscaled_load_does_not_pick_up_a_scaled_entry(mm_mesh):
    build_objects([str(mm_mesh)], PipelineParams.preset("fast", scale=0.001))
    message = _error(str(mm_mesh))
    assert "built before with --scale 0.001" in message
    assert "pass the same scale again" in message
    assert f"`ggn-bench run ... --objects {mm_mesh.resolve()} --scale 0.001`" in message


def test_scale_and_no_scale_never_share_an_entry(tmp_path, small_mesh):
    path = tmp_path / "capsule.stl"
    small_mesh.export(path)
    plain, scaled = load_object(str(path)), load_object(str(path), scale=1.0)
    assert plain.scale is None and scaled.scale == 1.0
    assert plain.asset_hash != scaled.asset_hash and plain.cache_path != scaled.cache_path


def test_scale_is_for_mesh_files_only(isolated_env, mm_mesh):
    message = _error("proc40/cube_small", scale=0.001)
    assert message.startswith("proc40/cube_small: --scale 0.001 applies to mesh files")
    # a mixed list fails before any work, naming the objects it does not apply to
    with pytest.raises(ObjectError, match=r"^proc40/cube_small, proc40/sphere_small: --scale"):
        build_objects(
            [str(mm_mesh), "proc40/cube_small", "proc40/sphere_small"],
            PipelineParams.preset("fast", scale=0.001),
        )
    root = isolated_env / "objects"
    assert not root.exists() or not [p for p in root.iterdir() if not p.name.startswith(".")]


def test_scale_must_be_a_positive_number(mm_mesh):
    for bad in (0.0, -0.001, float("nan"), float("inf")):
        assert "scale must be a positive number" in _error(str(mm_mesh), scale=bad)


def test_too_large_dataset_object_does_not_suggest_scale(tmp_path):
    from ggn_bench.objects import ObjectDirs

    write_gso_folder(tmp_path, "Huge_Crate", trimesh.creation.box(extents=[3.0, 1.0, 1.0]))
    message = _error("gso/Huge_Crate", data=ObjectDirs(gso=tmp_path))
    assert "largest extent is 3 m" in message and "not a hand-sized object" in message
    assert "--scale 0.0" not in message

"""The processing pipeline and its cache: steps, determinism, errors, atomicity."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh

from ggn_bench.errors import ObjectError
from ggn_bench.objects import PipelineParams, build_objects, load_object
from ggn_bench.objects import process as P
from ggn_bench.objects.cache import ENTRY_FILES, is_complete

from .conftest import assert_outward

QUICK = ["proc40/cube_small", "proc40/sphere_small", "proc40/pyramid_small", "proc40/blob_5"]


def _entry_bytes(path: Path) -> dict[str, bytes]:
    return {f: (path / f).read_bytes() for f in ENTRY_FILES}


def test_asset_interface():
    asset = load_object("proc40/cube_small", preset="fast")
    assert asset.name == "proc40/cube_small" and asset.source.startswith("procedural:box")
    assert asset.points.shape == (1024, 3) and asset.points.dtype == np.float32
    assert asset.normals.shape == (1024, 3) and asset.curvature.shape == (1024,)
    np.testing.assert_allclose(np.linalg.norm(asset.normals, axis=1), 1, atol=1e-5)
    np.testing.assert_allclose(asset.mesh.bounds.mean(axis=0), 0, atol=1e-12)  # centred
    assert len(asset.convex_parts) == 1 and asset.meta["coacd"]["parts"] == 1
    # a 4 cm cube at 500 kg/m^3: 32 g, I = m a^2 / 6
    assert asset.mass == pytest.approx(0.032, rel=1e-6)
    np.testing.assert_allclose(asset.center_of_mass, 0, atol=1e-9)
    np.testing.assert_allclose(
        asset.inertia, np.eye(3) * 0.032 * 0.04**2 / 6, rtol=1e-6, atol=1e-12
    )
    assert asset.cache_path.is_dir() and asset.cache_path.name == asset.asset_hash
    assert load_object("proc40/cube_small", density=1000).mass == pytest.approx(0.064)


def test_parameters_are_recorded_and_change_the_key():
    fast, paper = (
        load_object("proc40/cube_small", "fast"),
        load_object("proc40/cube_small", "paper"),
    )
    assert fast.asset_hash != paper.asset_hash
    assert fast.meta["params"]["coacd"]["threshold"] == P.PRESETS["fast"].threshold
    assert paper.meta["params"]["coacd"] == P.CoacdParams().__dict__
    assert load_object("proc40/cube_small", num_points=256).points.shape == (256, 3)


def test_curvature_of_a_sphere_is_one_over_radius():
    asset = load_object("proc40/sphere_medium")
    assert np.median(asset.curvature) == pytest.approx(1 / 0.0325, rel=0.05)


@pytest.mark.parametrize("name", ["proc40/sphere_small", "proc40/torus_small", "proc40/blob_5"])
def test_normals_point_outward(name):
    asset = load_object(name)
    assert_outward(asset.mesh, asset.points, asset.normals)


def test_clean_fixes_inverted_and_duplicated_input(small_mesh):
    inverted = trimesh.Trimesh(small_mesh.vertices, small_mesh.faces[:, ::-1], process=False)
    soup = trimesh.Trimesh(
        inverted.vertices[inverted.faces].reshape(-1, 3),
        np.arange(len(inverted.faces) * 3).reshape(-1, 3),
        process=False,
    )  # unmerged
    degenerate = np.vstack([soup.faces, [[0, 0, 1]]])
    mesh = P.clean(trimesh.Trimesh(soup.vertices, degenerate, process=False), "test")
    assert mesh.is_watertight and mesh.volume > 0 and len(mesh.faces) == len(small_mesh.faces)
    points = P.sample_points(mesh, P.PointParams(count=200))
    assert_outward(mesh, points.points, points.normals)


def test_build_is_byte_identical_across_caches(tmp_path, monkeypatch):
    params = PipelineParams.preset("fast")
    first = build_objects(QUICK, params)
    monkeypatch.setenv("GGN_BENCH_CACHE", str(tmp_path / "second"))
    second = build_objects(QUICK, params)
    for a, b in zip(first, second, strict=True):
        assert a.status == b.status == "built" and a.asset_hash == b.asset_hash
        assert _entry_bytes(a.cache_path) == _entry_bytes(b.cache_path)


@pytest.mark.slow
def test_all_of_proc40_is_byte_identical_across_two_builds(tmp_path, monkeypatch):
    from ggn_bench.objects import resolve_object_set

    names, params = resolve_object_set("proc40"), PipelineParams.preset("fast")
    first = build_objects(names, params, workers=2)
    monkeypatch.setenv("GGN_BENCH_CACHE", str(tmp_path / "second"))
    second = build_objects(names, params, workers=2)
    for a, b in zip(first, second, strict=True):
        assert _entry_bytes(a.cache_path) == _entry_bytes(b.cache_path), a.name


def test_second_build_is_a_no_op():
    params = PipelineParams.preset("fast")
    first = build_objects(QUICK[:2], params)
    stamps = [os.stat(r.cache_path / "parts.npz").st_mtime_ns for r in first]
    second = build_objects(QUICK[:2], params)
    assert [r.status for r in second] == ["cached", "cached"]
    assert [os.stat(r.cache_path / "parts.npz").st_mtime_ns for r in second] == stamps


# --- errors ------------------------------------------------------------------------------


def test_corrupt_mesh_file_is_a_clear_error(tmp_path):
    stl = tmp_path / "corrupt.stl"
    stl.write_bytes(b"\x00\x13garbage" * 50)
    with pytest.raises(ObjectError, match=r"corrupt\.stl: contains no triangles"):
        load_object(str(stl))
    ply = tmp_path / "corrupt.ply"
    ply.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nend_header\n\x01")
    with pytest.raises(ObjectError, match=r"corrupt\.ply: "):
        load_object(str(ply))


def test_empty_mesh_is_a_clear_error(tmp_path):
    obj = tmp_path / "empty.obj"
    obj.write_text("# no faces\nv 0 0 0\nv 0.1 0 0\nv 0 0.1 0\n")
    with pytest.raises(ObjectError, match=r"empty\.obj: contains no triangles"):
        load_object(str(obj))
    with pytest.raises(ObjectError, match="mesh is empty"):
        P.validate(trimesh.Trimesh(), "x", P.ValidateParams())


def test_non_finite_mesh_is_a_clear_error(small_mesh):
    bad = small_mesh.copy()
    bad.vertices[0] = np.nan
    with pytest.raises(ObjectError, match="non-finite"):
        P.validate(bad, "x", P.ValidateParams())


def test_three_metre_object_is_a_clear_error(tmp_path):
    path = tmp_path / "crate.stl"
    trimesh.creation.box(extents=[3.0, 1.0, 1.0]).export(path)
    with pytest.raises(
        ObjectError, match=r"crate\.stl: largest extent is 3 m, outside 1 cm to 50 cm.*--scale"
    ):
        load_object(str(path))
    asset = load_object(str(path), scale=0.05)  # the user states the units: 15 cm
    assert asset.name == str(path.resolve())
    np.testing.assert_allclose(asset.mesh.extents, [0.15, 0.05, 0.05])


def test_unknown_names_are_clear_errors():
    with pytest.raises(ObjectError, match="no shape 'spoon'"):
        load_object("proc40/spoon")
    with pytest.raises(ObjectError, match="unknown object 'nope/x'"):
        load_object("nope/x")
    with pytest.raises(ObjectError, match="unknown CoACD preset 'slow'"):
        load_object("proc40/cube_small", preset="slow")


# --- atomicity ---------------------------------------------------------------------------

_BUILD_SCRIPT = textwrap.dedent("""
    from ggn_bench.objects import PipelineParams, build_objects
    build_objects({names!r}, PipelineParams.preset("fast"))
""")


def _run_build(names: list[str]) -> subprocess.Popen:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.Popen(
        [sys.executable, "-c", _BUILD_SCRIPT.format(names=names)],
        env=env,
        cwd=Path(__file__).resolve().parents[2],
    )


def test_killed_build_leaves_the_cache_valid(isolated_env):
    root = isolated_env / "objects"
    names = ["proc40/torus_small", "proc40/cube_small"]
    proc = _run_build(names)
    deadline = time.monotonic() + 60
    while not list(root.glob(".tmp-*")) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.02)
    assert list(root.glob(".tmp-*")), "the build never started an entry"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    entries = [p for p in root.iterdir() if not p.name.startswith(".")]
    assert all(is_complete(p) for p in entries)  # nothing half-written under a real key
    results = build_objects(names, PipelineParams.preset("fast"))
    assert all(r.status in ("built", "cached") and is_complete(r.cache_path) for r in results)
    assert not list(root.glob(".tmp-*"))  # the next builder of that key cleared the leftovers
    assert load_object("proc40/torus_small").points.shape == (1024, 3)


def test_concurrent_builders_of_one_object_agree(isolated_env):
    procs = [_run_build(["proc40/torus_small"]) for _ in range(2)]
    assert [p.wait(timeout=120) for p in procs] == [0, 0]
    entries = [p for p in (isolated_env / "objects").iterdir() if not p.name.startswith(".")]
    assert len(entries) == 1 and is_complete(entries[0])
    assert (
        build_objects(["proc40/torus_small"], PipelineParams.preset("fast"))[0].status == "cached"
    )

"""Loaders of the datasets users have: GSO folders and archives, CMapDataset, mesh files."""

from __future__ import annotations

import hashlib
import zipfile

import numpy as np
import pytest

from ggn_bench.errors import ObjectError
from ggn_bench.objects import ObjectDirs, load_object, resolve_object_set, resolve_source
from ggn_bench.objects import process as P
from ggn_bench.objects.sources import FileSource, MissingDataError, ZipSource

from .conftest import write_gso_folder

BENCH40 = resolve_object_set("bench40")


def test_gso_official_folder_layout(tmp_path, small_mesh):
    write_gso_folder(tmp_path, "Tiny_Capsule", small_mesh)
    source = resolve_source("gso/Tiny_Capsule", ObjectDirs(gso=tmp_path))
    assert isinstance(source, FileSource) and source.kind == "gso"
    mesh = source.load()
    np.testing.assert_allclose(mesh.bounds, small_mesh.bounds, atol=1e-7)
    asset = load_object("gso/Tiny_Capsule", data=ObjectDirs(gso=tmp_path))
    assert asset.name == "gso/Tiny_Capsule" and asset.source.endswith(
        "Tiny_Capsule/meshes/model.obj"
    )


def test_gso_zip_archive(tmp_path, small_mesh):
    """A per-object archive as downloaded (files at the archive root) gives the same object."""
    folder = write_gso_folder(tmp_path / "unpacked", "Tiny_Capsule", small_mesh)
    archives = tmp_path / "archives"
    archives.mkdir()
    with zipfile.ZipFile(archives / "Tiny_Capsule.zip", "w") as zf:
        for file in sorted(folder.rglob("*")):
            if file.is_file():
                zf.write(file, file.relative_to(folder).as_posix())
    source = resolve_source("gso/Tiny_Capsule", ObjectDirs(gso=archives))
    assert isinstance(source, ZipSource) and source.member == "meshes/model.obj"
    folder_source = resolve_source("gso/Tiny_Capsule", ObjectDirs(gso=tmp_path / "unpacked"))
    assert (
        hashlib.sha256(source.read_bytes()).digest()
        == hashlib.sha256(folder_source.read_bytes()).digest()
    )
    zipped = load_object("gso/Tiny_Capsule", data=ObjectDirs(gso=archives))
    unpacked = load_object("gso/Tiny_Capsule", data=ObjectDirs(gso=tmp_path / "unpacked"))
    assert zipped.asset_hash == unpacked.asset_hash  # content-addressed: same bytes, same entry
    assert (
        "Tiny_Capsule.zip!meshes/model.obj"
        in resolve_source("gso/Tiny_Capsule", ObjectDirs(gso=archives)).location
    )
    assert resolve_object_set("gso-train", ObjectDirs(gso=archives)) == ["gso/Tiny_Capsule"]


def test_user_mesh_file(tmp_path, small_mesh):
    for suffix in ("stl", "ply", "glb", "obj"):
        path = tmp_path / f"thing.{suffix}"
        small_mesh.export(path)
        assert resolve_object_set(str(path)) == [str(path.resolve())]
        mesh = P.clean(resolve_source(str(path)).load(), str(path))
        assert mesh.is_watertight and mesh.volume == pytest.approx(small_mesh.volume, rel=1e-6)
    with pytest.raises(ObjectError, match="no such mesh file"):
        resolve_object_set(str(tmp_path / "absent.stl"))


def test_data_dirs_precedence(tmp_path, monkeypatch):
    dirs = {k: tmp_path / k for k in ("opt", "env", "cfg")}
    for d in dirs.values():
        d.mkdir()
    config = tmp_path / "config.yaml"
    config.write_text(f"objects:\n  gso_dir: {dirs['cfg']}\n  cmap_dir: {dirs['cfg']}\n")
    monkeypatch.setenv("GGN_BENCH_CONFIG", str(config))
    assert ObjectDirs.discover() == ObjectDirs(dirs["cfg"], dirs["cfg"])
    monkeypatch.setenv("GGN_GSO_DIR", str(dirs["env"]))
    assert ObjectDirs.discover().gso == dirs["env"]
    assert ObjectDirs.discover(gso_dir=dirs["opt"]).gso == dirs["opt"]
    with pytest.raises(ObjectError, match="not a directory .from --cmap-dir"):
        ObjectDirs.discover(cmap_dir=tmp_path / "nope")


def test_bench40_names_and_missing_data_error():
    assert len(BENCH40) == 40
    assert (
        sum(n.startswith("cmap/") for n in BENCH40) == 10
        and sum(n.startswith("gso/") for n in BENCH40) == 30
    )
    from ggn_bench.objects import PipelineParams, build_objects

    with pytest.raises(ObjectError) as err:
        build_objects(BENCH40, PipelineParams.preset("fast"), label="bench40")
    message = str(err.value)
    assert "\n" not in message and message.startswith("bench40: 40 of 40 objects are not available")
    assert "gso/Germanium_GE132" in message and "cmap/ycb+pear" in message
    assert "--gso-dir" in message and "GGN_CMAP_DIR" in message and "--objects proc40" in message
    with pytest.raises(MissingDataError, match="gso/5_HTP: no GSO directory is set"):
        load_object("gso/5_HTP")


# --- the reference copies in ../shared ----------------------------------------------------


@pytest.mark.shared_data
def test_cmap_loader_reads_shared(shared_objects):
    data = ObjectDirs(gso=shared_objects / "gso", cmap=shared_objects / "cmap")
    for name in [n for n in BENCH40 if n.startswith("cmap/")]:
        source = resolve_source(name, data)
        assert source.kind == "cmap" and source.location.endswith(".stl")
        mesh = P.clean(P.validate(source.load(), name, P.ValidateParams()), name)
        assert 0.04 < mesh.extents.max() < 0.3 and len(mesh.faces) > 100


@pytest.mark.shared_data
def test_all_of_bench40_resolves_from_shared(shared_objects):
    data = ObjectDirs(gso=shared_objects / "gso", cmap=shared_objects / "cmap")
    kinds = [resolve_source(n, data).kind for n in BENCH40]
    assert kinds.count("gso") == 30 and kinds.count("cmap") == 10


@pytest.mark.shared_data
def test_training_sets_are_disjoint_from_bench40(shared_objects):
    data = ObjectDirs(gso=shared_objects / "gso", cmap=shared_objects / "cmap")
    cmap_train, gso_train = (
        resolve_object_set("cmap-train", data),
        resolve_object_set("gso-train", data),
    )
    assert (
        len(cmap_train) == 46
    )  # 48 in the split; banana and stanford_bunny are absent from the copy
    assert "cmap/contactdb+banana" not in cmap_train and "cmap/ycb+power_drill" in cmap_train
    # gso-train is every GSO object in the folder that is not in bench40: count it from the folder
    # (official layout or archive), so adding objects to the copy does not break the test
    gso = shared_objects / "gso"
    in_folder = {p.name for p in gso.iterdir() if (p / "meshes" / "model.obj").is_file()} | {
        p.stem for p in gso.glob("*.zip")
    }
    bench40_gso = {n.removeprefix("gso/") for n in BENCH40 if n.startswith("gso/")}
    assert bench40_gso <= in_folder  # the copy holds all 30 bench40 GSO objects
    assert sorted(gso_train) == sorted(f"gso/{n}" for n in in_folder - bench40_gso)
    assert len(gso_train) == len(in_folder) - 30 > 0
    assert not (set(cmap_train) | set(gso_train)) & set(BENCH40)


@pytest.mark.shared_data
def test_a_shared_object_builds(shared_objects):
    data = ObjectDirs(gso=shared_objects / "gso", cmap=shared_objects / "cmap")
    asset = load_object("gso/Germanium_GE132", data=data)
    assert asset.points.shape == (1024, 3) and len(asset.convex_parts) >= 1
    assert 0.005 < asset.mass < 0.2 and np.abs(asset.mesh.bounds.mean(axis=0)).max() < 1e-9


def test_gso_zip_without_model_is_a_clear_error(tmp_path):
    with zipfile.ZipFile(tmp_path / "Broken.zip", "w") as zf:
        zf.writestr("readme.txt", "nothing here")
    with pytest.raises(ObjectError, match=r"Broken\.zip: has no meshes/model\.obj"):
        resolve_source("gso/Broken", ObjectDirs(gso=tmp_path))

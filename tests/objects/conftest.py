"""Fixtures for the object tests: an empty cache per test and no leaked user configuration."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from ggn_bench.paths import shared_data_dir


@pytest.fixture(autouse=True)
def isolated_env(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A fresh GGN_BENCH_CACHE, no dataset variables, and a config file that does not exist."""
    cache = tmp_path / "cache"
    monkeypatch.setenv("GGN_BENCH_CACHE", str(cache))
    monkeypatch.setenv("GGN_BENCH_CONFIG", str(tmp_path / "no-config.yaml"))
    monkeypatch.delenv("GGN_GSO_DIR", raising=False)
    monkeypatch.delenv("GGN_CMAP_DIR", raising=False)
    return cache


@pytest.fixture
def shared_objects() -> Path:
    """``../shared/data/objects`` (GSO and CMapDataset copies), or skip."""
    root = shared_data_dir()
    if (
        root is None
        or not (root / "objects" / "gso").is_dir()
        or not (root / "objects" / "cmap").is_dir()
    ):
        pytest.skip(
            "reference data ../shared/data/objects is absent (set GGN_SHARED_DATA to its data folder)"
        )
    return root / "objects"


@pytest.fixture
def small_mesh() -> trimesh.Trimesh:
    """A 6 cm capsule: curved, watertight and quick to decompose."""
    return trimesh.creation.capsule(height=0.03, radius=0.015, count=[16, 8])


def write_gso_folder(root: Path, name: str, mesh: trimesh.Trimesh) -> Path:
    """An object in the official GSO layout: meshes/model.obj + model.mtl + the texture."""
    (root / name / "meshes").mkdir(parents=True)
    (root / name / "materials" / "textures").mkdir(parents=True)
    (root / name / "meshes" / "model.obj").write_text(
        "mtllib model.mtl\nusemtl material_0\n"
        + trimesh.exchange.obj.export_obj(mesh, include_normals=False)
    )
    (root / name / "meshes" / "model.mtl").write_text(
        "newmtl material_0\nmap_Kd ../materials/textures/texture.png\n"
    )
    (root / name / "materials" / "textures" / "texture.png").write_bytes(
        b"\x89PNG\r\n\x1a\n" + bytes(16)
    )
    (root / name / "model.config").write_text(f"<model><name>{name}</name></model>\n")
    return root / name


def assert_outward(
    mesh: trimesh.Trimesh, points: np.ndarray, normals: np.ndarray, eps: float = 5e-4
) -> None:
    """Stepping along the normal leaves a watertight mesh; stepping against it enters."""
    assert mesh.is_watertight
    outside = mesh.contains(points + eps * normals)
    inside = mesh.contains(points - eps * normals)
    assert outside.mean() < 0.02 and inside.mean() > 0.98, (outside.mean(), inside.mean())


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Slow object tests run only when asked for (``-m slow`` or GGN_RUN_SLOW=1): the suite stays fast."""
    import os

    if "slow" in (config.option.markexpr or "") or os.environ.get("GGN_RUN_SLOW") == "1":
        return
    skip = pytest.mark.skip(reason="slow: run with -m slow or GGN_RUN_SLOW=1")
    here = Path(__file__).parent
    for item in items:
        if "slow" in item.keywords and here in Path(item.fspath).parents:
            item.add_marker(skip)

"""Meshes with no volume (sheets) are rejected instead of getting a mass CoACD invented."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from ggn_bench.errors import ObjectError
from ggn_bench.objects import ObjectDirs, load_object, resolve_object_set, resolve_source
from ggn_bench.objects import process as P

RECT = trimesh.Trimesh(
    [[0, 0, 0], [0.1, 0, 0], [0.1, 0.05, 0], [0, 0.05, 0]], [[0, 1, 2], [0, 2, 3]], process=False
)


def _no_volume(path) -> str:
    with pytest.raises(ObjectError) as err:
        load_object(str(path))
    message = str(err.value)
    assert "\n" not in message and message.startswith(f"{path.resolve()}: mesh has no volume")
    return message


def test_a_flat_rectangle_is_rejected(tmp_path):
    path = tmp_path / "rect.obj"
    RECT.export(path)
    assert "flat (zero thickness" in _no_volume(path)


def test_a_box_with_one_zero_extent_is_rejected(tmp_path):
    path = tmp_path / "flat_box.stl"
    trimesh.creation.box(extents=[0.1, 0.05, 0.0]).export(path)
    assert "flat (zero thickness" in _no_volume(path)


def test_a_tilted_sheet_is_rejected(tmp_path):
    path = tmp_path / "tilted.ply"
    tilted = RECT.copy()
    tilted.apply_transform(trimesh.transformations.rotation_matrix(0.7, [1, 1, 0]))
    assert tilted.extents.min() > 0.01  # not flat along any coordinate axis
    tilted.export(path)
    assert "flat (zero thickness" in _no_volume(path)


def test_a_closed_but_collapsed_shell_is_rejected(tmp_path):
    path = tmp_path / "foil_tube.stl"
    tube = trimesh.creation.annulus(r_min=0.03, r_max=0.030005, height=0.05, sections=32)
    assert tube.is_watertight and P.thickness(tube.vertices) > 0.05  # not flat: closed, 5 um wall
    tube.export(path)
    assert "closed but encloses" in _no_volume(path)


def test_a_thin_but_real_object_is_accepted(tmp_path):
    path = tmp_path / "card.stl"
    trimesh.creation.box(extents=[0.085, 0.054, 0.00076]).export(path)  # a credit card
    asset = load_object(str(path))
    assert asset.mass == pytest.approx(500 * 0.085 * 0.054 * 0.00076, rel=0.05)


def test_a_sheet_cached_before_the_check_is_rejected_on_load(tmp_path, monkeypatch):
    path = tmp_path / "rect.obj"
    RECT.export(path)
    with monkeypatch.context() as m:  # as the pipeline did before sheets were rejected
        m.setattr(P, "check_volume", lambda *a, **k: None)
        m.setattr(
            P,
            "mass_properties",
            lambda parts, where="": P.MassProperties(9.2e-6, np.zeros(3), np.eye(3) * 1e-9),
        )
        assert load_object(str(path)).cache_path.is_dir()
    assert "flat (zero thickness" in _no_volume(path)


def test_mass_properties_of_volumeless_parts_are_an_error():
    with pytest.raises(ObjectError, match=r"x\.stl: the convex parts have no volume"):
        P.mass_properties([RECT], "x.stl")


def test_no_proc40_object_is_rejected():
    for name in resolve_object_set("proc40"):
        mesh = P.clean(P.validate(resolve_source(name).load(), name, P.ValidateParams()), name)
        P.check_volume(mesh, name)


@pytest.mark.shared_data
def test_no_bench40_object_is_rejected(shared_objects):
    data = ObjectDirs(gso=shared_objects / "gso", cmap=shared_objects / "cmap")
    for name in resolve_object_set("bench40", data):
        mesh = P.clean(
            P.validate(resolve_source(name, data).load(), name, P.ValidateParams()), name
        )
        P.check_volume(mesh, name)

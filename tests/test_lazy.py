"""The one lazy-export helper: names resolve to their modules' objects on first use (relative,
absolute and renamed), are then plain attributes, and an unknown name is an AttributeError that
names the package; the packages that use it import none of their heavy modules up front."""

from __future__ import annotations

import subprocess
import sys
import types
from pathlib import Path

import pytest

from ggn_bench.lazy import lazy_exports

ROOT = Path(__file__).resolve().parents[1]


def test_names_resolve_on_first_use_and_are_then_kept(monkeypatch) -> None:
    pkg = types.ModuleType("fakepkg")
    monkeypatch.setitem(sys.modules, "fakepkg", pkg)
    names, getattr_, dir_ = lazy_exports("fakepkg", {"Path": "pathlib", "join": "os.path:join",
                                                     "GGNError": "ggn_bench.errors"}, hint=" (see fakepkg)")
    pkg.__getattr__ = getattr_
    assert names == ["GGNError", "Path", "join"] and dir_() == names
    import os.path
    import pathlib

    from ggn_bench.errors import GGNError

    assert pkg.Path is pathlib.Path and pkg.join is os.path.join and pkg.GGNError is GGNError
    assert vars(pkg)["Path"] is pathlib.Path  # kept: no second lookup through __getattr__
    with pytest.raises(AttributeError, match=r"module 'fakepkg' has no attribute 'nope' \(see fakepkg\)"):
        pkg.nope  # noqa: B018


def test_relative_names_resolve_against_the_package() -> None:
    import baselines.dro_grasp as dro
    from baselines.dro_grasp.config import DROConfig

    assert dro.DROConfig is DROConfig and "DROConfig" in dir(dro)
    with pytest.raises(AttributeError, match="'baselines.dro_grasp' has no attribute 'Nope'"):
        dro.Nope  # noqa: B018


def test_the_lazy_packages_import_no_torch() -> None:
    code = ("import sys, ggn_bench.api, ggn_bench.hands, ggn_bench.graspgraphnet, baselines.dro_grasp, "
            "baselines.tro_grasp, baselines.gendexgrasp; print('torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "False"

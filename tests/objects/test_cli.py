"""``ggn-bench objects``: list, build and show, with --json."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from ggn_bench.errors import ObjectError
from ggn_bench.objects.cli import app

runner = CliRunner()


def _json(args: list[str]):
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def test_list_sets_and_objects():
    sets = {row["set"]: row for row in _json(["list", "--json"])}
    assert {"bench40", "proc40", "cmap-train", "gso-train", "proc-train"} <= set(sets)
    assert (
        sets["proc40"]["objects"] == 40 and sets["gso-train"]["objects"] is None
    )  # no GSO dir set
    rows = _json(["list", "--set", "bench40", "--json"])
    assert len(rows) == 40 and not any(r["available"] for r in rows)
    assert runner.invoke(app, ["list", "--set", "proc40"]).exit_code == 0


def test_build_then_show():
    rows = _json(
        ["build", "--set", "proc40/cube_small,proc40/pyramid_small", "--workers", "1", "--json"]
    )
    assert [r["status"] for r in rows] == ["built", "built"]
    assert [r["status"] for r in _json(["build", "--set", "proc40/cube_small", "--json"])] == [
        "cached"
    ]
    info = _json(["show", "proc40/cube_small", "--json"])
    assert info["mass_kg"] == pytest.approx(0.032) and info["convex_parts"] == 1
    assert info["cache_path"] == rows[0]["cache_path"]
    text = runner.invoke(app, ["show", "proc40/cube_small"]).stdout
    assert "4.0 x 4.0 x 4.0 cm" in text and "32.0 g" in text


def test_user_errors_surface_as_object_errors():
    result = runner.invoke(app, ["build", "--set", "bench40"])
    assert isinstance(result.exception, ObjectError) and "--objects proc40" in str(result.exception)
    result = runner.invoke(app, ["show", "proc40/cube_small", "--preset", "bogus"])
    assert isinstance(result.exception, ObjectError)

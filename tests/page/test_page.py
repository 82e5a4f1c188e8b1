"""The HTML page's structure: tables with coloured rate cells, inlined images, drill-down links,
the 3-D viewers and their cap, the header, and the ``report --format html`` command."""

from __future__ import annotations

import base64
import json
import os
import re
import shutil
import stat
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import trimesh
from plotly.offline import get_plotlyjs

from ggn_bench.page.build import build_page
from ggn_bench.page.drill import failure_reason
from ggn_bench.page.mesh import MAX_FACES, decimate
from ggn_bench.page.viewer import choose_groups
from ggn_bench.report.cli import PageRequest
from ggn_bench.report.tables import build_tables

from .conftest import HANDS, OBJECTS, REFERENCE


class Elements(HTMLParser):
    """Start tags with their attributes, in document order, and the text inside each ``<h3>``."""

    def __init__(self, text: str) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict[str, str]]] = []
        self.h3: list[str] = []
        self._in_h3 = False
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, {k: v or "" for k, v in attrs}))
        if tag == "h3":
            self._in_h3 = True
            self.h3.append("")

    def handle_endtag(self, tag):
        if tag == "h3":
            self._in_h3 = False

    def handle_data(self, data):
        if self._in_h3:
            self.h3[-1] += data

    def all(self, tag: str, **attrs: str) -> list[dict[str, str]]:
        return [a for t, a in self.tags if t == tag and all(a.get(k) == v for k, v in attrs.items())]


@pytest.fixture(scope="module")
def page(built_page) -> Elements:
    return Elements(built_page.text)


def test_every_report_table_is_on_the_page_with_rate_cells_coloured(built_page, page) -> None:
    tables = build_tables(built_page.df, built_page.metas)
    assert all(t.title in page.h3 for t in tables)
    assert len(page.all("table")) >= len(tables) + 2  # + runs and packages
    # heuristic on barrett over the three objects: 10 + 8 + 10 of 30 (results/reference)
    cell = re.search(r'<td class="rate" style="background:([^"]+)" title="([^"]+)">93.33 \(28/30\)</td>',
                     built_page.text)
    assert cell is not None
    assert cell.group(1) == "hsl(112,60%,80%)" and cell.group(2) == "95% Wilson interval 78.7-98.2 % (28 of 30 trials)"
    # graspgraphnet on barrett over the same objects: 5 + 5 + 4 of 30, a hue that far towards red
    low = re.search(r'<td class="rate" style="background:([^"]+)" title="[^"]+">46.67 \(14/30\)</td>', built_page.text)
    assert low is not None and low.group(1) == "hsl(56,60%,80%)"


def test_links_resolve_and_every_pair_has_a_drill_down(built_page, page) -> None:
    ids = {a["id"] for _, a in page.tags if "id" in a}
    links = [a["href"][1:] for a in page.all("a") if a.get("href", "").startswith("#")]
    assert links and set(links) <= ids
    drills = page.all("section", **{"class": "drill"})
    assert len(drills) == 2 * len(HANDS) * len(OBJECTS) == built_page.summary.drills
    assert {d["id"] for d in drills} <= set(links)  # each one is linked from its objects table


def test_objects_are_listed_best_first(built_page) -> None:
    block = built_page.text.split("<h3>heuristic on allegro</h3>")[1].split("</table>")[0]
    rates = [float(r) for r in re.findall(r">(\d+\.\d+) \(\d+/\d+\)<", block)]
    assert len(rates) == len(OBJECTS) and rates == sorted(rates, reverse=True) and rates[0] > rates[-1]


def test_images_are_inlined_plots_and_capped_drawings(built_page, page) -> None:
    sources = [a["src"] for a in page.all("img")]
    assert sources and all(s.startswith("data:image/") for s in sources)
    pngs = [base64.b64decode(s.split(",", 1)[1]) for s in sources if s.startswith("data:image/png")]
    jpegs = [base64.b64decode(s.split(",", 1)[1]) for s in sources if s.startswith("data:image/jpeg")]
    assert len(pngs) == built_page.summary.plots == 2 and all(p.startswith(b"\x89PNG") for p in pngs)
    assert len(jpegs) == built_page.request.max_rendered == built_page.summary.drawn
    assert all(j.startswith(b"\xff\xd8") and len(j) > 5000 for j in jpegs)
    assert built_page.text.count("not drawn: --max-rendered reached") == built_page.summary.drills - len(jpegs)


def test_nothing_is_fetched_from_elsewhere(built_page, page) -> None:
    assert not page.all("link") and not any(a.get("src") for t, a in page.tags if t == "script")
    own = built_page.text.replace(get_plotlyjs(), "")  # plotly.js holds link strings it never fetches
    assert len(own) < len(built_page.text) and not re.search(r'(src|href)="(https?:)?//', own)


def test_viewers_show_two_methods_side_by_side_under_the_cap(built_page, page) -> None:
    viewers = page.all("div", **{"class": "viewer"})
    assert len(viewers) == built_page.request.max_3d == built_page.summary.viewers
    specs = [json.loads(re.search(rf'id="{v["data-spec"]}">(.*?)</script>', built_page.text).group(1)
                        .replace("<\\/", "</"))
             for v in viewers]
    for spec in specs:
        obj, hand = spec["data"]
        assert obj["type"] == hand["type"] == "mesh3d" and 0 < len(hand["i"]) <= MAX_FACES
        assert len(obj["x"]) == len(obj["y"]) == len(obj["z"]) and max(obj["i"] + obj["j"] + obj["k"]) < len(obj["x"])
    assert specs[0]["data"][0]["name"] == specs[1]["data"][0]["name"]  # the same object ...
    captions = re.findall(r'<figcaption class="(?:ok|fail)">([^:<]+):', built_page.text)
    assert sorted(captions) == ["graspgraphnet", "heuristic"]  # ... by the two methods
    assert built_page.text.count("<script>/**\n* plotly.js") == 1


def test_header_says_what_was_run(built_page) -> None:
    for name, meta in built_page.metas.items():
        assert name in built_page.text and meta.protocol_hash in built_page.text
        assert meta.git_commit[:12] in built_page.text
        assert f"<td>{meta.packages['torch']}</td>" in built_page.text


def test_no_viewer_no_plotly(reference_subset, tmp_path: Path) -> None:
    df, metas, runs = reference_subset
    text, summary = build_page(df, metas, PageRequest(runs, tmp_path / "r.html", max_3d=0, renders=0, max_rendered=0))
    assert summary.viewers == summary.drawn == 0 and "plotly.js" not in text
    assert summary.size_bytes < 400_000 and "None embedded (--max-3d 0)" in text


def test_grasp_metrics_are_on_the_page_with_their_auc_table_and_roc_plot(reference_subset, tmp_path: Path) -> None:
    """Rows with grasp metrics (values made up here, related to success; computing them is
    tested in tests/metrics) give the page the report's metric tables and the ROC figure."""
    from ggn_bench.metrics.columns import METRICS_VERSION

    df, metas, runs = reference_subset
    df = df.copy()
    rng = np.random.default_rng(0)
    ok = df["success"].fillna(False).to_numpy(dtype=float)
    n = len(df)
    df["q1"] = 0.05 * ok + rng.uniform(0, 0.05, n)
    df["dfc"] = 2.0 - ok + rng.uniform(0, 1, n)
    df["qp_residual"] = rng.uniform(0, 1, n)
    df["contact_count"] = (2 + 2 * ok + rng.integers(0, 2, n)).astype("int64")
    df["contact_distance_mm"] = rng.uniform(0, 10, n)
    df["self_penetration_mm"] = rng.uniform(0, 1, n)
    df["metrics_version"] = METRICS_VERSION
    text, summary = build_page(df, metas, PageRequest(runs, tmp_path / "r.html", max_3d=0, renders=0, max_rendered=0))
    for title in ("Grasp metrics: force closure", "Grasp metrics: contacts and penetration",
                  "How well each grasp metric predicts success (ROC AUC)"):
        assert f"{title}</" in text, title
    assert "How well each grasp metric predicts success: ROC curves" in text, "the ROC figure with its caption"
    plain, plain_summary = build_page(*reference_subset[:2], PageRequest(runs, tmp_path / "p.html", max_3d=0, renders=0,
                                                                         max_rendered=0))
    assert "ROC AUC" not in plain and plain_summary.plots == summary.plots - 1, (
        "runs without metrics: no metric sections")


def test_report_command_writes_the_page_from_runs_found_deeper(tmp_path: Path, capsys) -> None:
    from ggn_bench.cli import main

    nested = tmp_path / "results" / "deeper"
    for run in REFERENCE.iterdir():
        shutil.copytree(run, nested / run.name)
    out = tmp_path / "out" / "report.html"
    old = os.umask(0o022)
    try:
        main(["report", str(tmp_path / "results"), "--format", "html", "--out", str(out),
              "--max-3d", "0", "--renders", "0"])
    finally:
        os.umask(old)
    err = capsys.readouterr().err
    assert "report of 2 runs:" in err and "graspgraphnet-smoke" in err and "heuristic-smoke" in err
    size = out.stat().st_size
    assert f"wrote {out} ({size / 1e6:.1f} MB:" in err and "56 drill-downs, 0 drawn, 0 3-D grasps" in err
    assert stat.S_IMODE(out.stat().st_mode) == 0o644
    assert out.read_text().count('class="drill"') == 56


def test_decimation_keeps_the_shape_within_the_budget() -> None:
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.05)  # 5120 faces
    v, f = decimate(sphere.vertices, sphere.faces, 1000)
    assert 200 < len(f) <= 1000 and f.max() < len(v)
    assert np.allclose(np.linalg.norm(v, axis=1), 0.05, atol=0.004)
    assert len(np.unique(np.sort(f, axis=1), axis=0)) == len(f)  # no face twice
    tri = v[f]
    outward = np.einsum("ij,ij->i", np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), tri.mean(axis=1))
    assert np.all(outward > 0)  # no face folded inwards (it would be lit as a dark hole)
    small_v, small_f = decimate(sphere.vertices, sphere.faces, 6000)
    assert small_f.shape == sphere.faces.shape


def test_viewer_choice_prefers_pairs_both_methods_ran_spread_over_hands() -> None:
    rows = []
    for hand, obj, label in [("allegro", "a", "m1"), ("allegro", "a", "m2"), ("allegro", "b", "m1"),
                             ("allegro", "b", "m2"), ("shadow", "a", "m1"), ("shadow", "a", "m2"),
                             ("barrett", "a", "m1")]:
        rows.append({"hand": hand, "object": obj, "label": label, "method": label, "failure": None})
    trials = pd.DataFrame(rows)
    assert choose_groups(trials, 8) == [("allegro", "a", ["m1", "m2"]), ("shadow", "a", ["m1", "m2"]),
                                        ("allegro", "b", ["m1", "m2"]), ("barrett", "a", ["m1"])]
    assert choose_groups(trials, 3) == [("allegro", "a", ["m1", "m2"]), ("barrett", "a", ["m1"])]
    assert choose_groups(trials, 0) == []


def test_failure_reasons_in_the_protocol_terms() -> None:
    base = {"failure": None, "contact_links": 3, "final_displacement_m": 0.05}
    assert (failure_reason(pd.Series(base), 0.02)
            == "the object moved more than the threshold (2 cm) under the perturbation")
    assert (failure_reason(pd.Series({**base, "contact_links": 0}), 0.02)
            == "no hand link touches the object after the squeeze")
    assert failure_reason(pd.Series({**base, "failure": "generator raised X\ntrace"}), 0.02) == "generator raised X"


def test_a_mesh_path_in_the_rows_is_not_read_unless_the_user_names_it(reference_subset, tmp_path: Path,
                                                                       monkeypatch) -> None:
    """A results folder from elsewhere whose object is a file path on this machine: the page does
    not load (CoACD, cache, embed) that file; with ``--mesh`` naming it, it does."""
    import ggn_bench.page.assets as assets_module

    secret = tmp_path / "elsewhere" / "secret.obj"
    secret.parent.mkdir()
    trimesh.creation.box([0.05, 0.05, 0.05]).export(secret)
    df, metas, runs = reference_subset
    one = df[df["object"] == OBJECTS[0]].head(4).copy()
    one["object"] = str(secret)
    loaded: list[str] = []
    real = assets_module.load_object
    monkeypatch.setattr(assets_module, "load_object", lambda name, **kw: loaded.append(name) or real(name, **kw))
    text, summary = build_page(one, metas, PageRequest(runs, tmp_path / "r.html", max_3d=1, renders=1, max_rendered=1))
    assert loaded == [] and "pass --mesh" in text
    build_page(one, metas, PageRequest(runs, tmp_path / "r2.html", max_3d=1, renders=1, max_rendered=1,
                                       mesh_files=(secret,)))
    assert loaded == [str(secret)]

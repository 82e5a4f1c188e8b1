"""The whole page: header, the report's tables, its plots, objects per (method, hand) with their
drill-downs, and the 3-D viewers, in one self-contained HTML file.

Registered by ``ggn_bench.cli`` as the report's "html" writer; the tables and figures are the
report's own (``build_tables``, ``write_plots``), so the page and the Markdown agree.
"""

from __future__ import annotations

import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path

import pandas as pd
from plotly.offline import get_plotlyjs

from ggn_bench.fileio import atomic_write
from ggn_bench.hands.names import hand_sort_key
from ggn_bench.objects.sources import mesh_path_name
from ggn_bench.page.assets import Assets
from ggn_bench.page.drill import Drill, draw, make_drill, meta_of
from ggn_bench.page.html import CSS, esc, header_html, image, json_script, rate_html, table_html
from ggn_bench.page.viewer import Viewer, build_viewers
from ggn_bench.report.cli import PageRequest
from ggn_bench.report.frame import trials_frame
from ggn_bench.report.labels import label_sort_key
from ggn_bench.report.plots import write_plots
from ggn_bench.report.tables import build_tables
from ggn_bench.store import RunMeta

PLOT_CAPTIONS = {"success": "Success per hand (95% Wilson intervals)", "per_object": "Per-object success",
                 "ablations": "Ablations: difference to the default run (forest plot)",
                 "roc": "How well each grasp metric predicts success: ROC curves, AUC in the legend (docs/metrics.md)"}

# draws every viewer once plotly has loaded; data-viewers-drawn tells a test (or a reader) it is done
INIT_VIEWERS = """
(function(){var divs=document.querySelectorAll('.viewer[data-spec]');var done=[];
divs.forEach(function(div){var s=JSON.parse(document.getElementById(div.dataset.spec).textContent);
done.push(Plotly.newPlot(div,s.data,s.layout,{displaylogo:false,responsive:true}));});
Promise.all(done).then(function(){document.body.setAttribute('data-viewers-drawn',String(done.length));});})();
"""


@dataclass(frozen=True)
class PageSummary:
    """What the page holds, for the line ``report`` prints."""

    size_bytes: int
    tables: int
    plots: int
    drills: int
    drawn: int
    viewers: int

    def line(self, out: Path) -> str:
        return (f"wrote {out} ({self.size_bytes / 1e6:.1f} MB: {self.tables} tables, {self.plots} plots, "
                f"{self.drills} drill-downs, {self.drawn} drawn, {self.viewers} 3-D grasps)")


def write_page(df: pd.DataFrame, metas: Mapping[str, RunMeta], request: PageRequest) -> str:
    """Write the page to ``request.out`` (atomically, with the umask's mode); the line to print."""
    text, summary = build_page(df, metas, request)
    atomic_write(request.out, text.encode())
    return summary.line(request.out)


def one_chunk(df: pd.DataFrame) -> pd.DataFrame:
    """``df`` with every Arrow-backed string column in one chunk. The rows of N runs arrive as
    the concatenation of one Parquet chunk per (run, hand, object), and selecting rows from a
    column of that many chunks costs time in their number: with a drill-down per (run, hand,
    object), the page's cost grew with the square of the runs (docs/report-html.md, cost)."""
    out = df.copy()
    for name in out.columns:
        if isinstance(out[name].dtype, pd.StringDtype):
            out[name] = pd.array(out[name].to_numpy(dtype=object), dtype=out[name].dtype)
    return out


def page_trials(df: pd.DataFrame, metas: Mapping[str, RunMeta]) -> pd.DataFrame:
    """The store's rows with the report's ``label`` and ``ok`` and the run ``folder`` they came from.

    A row is tied to its folder as the report ties it (folder name, else the id its meta.json
    hashes to). Rows that match neither (a run folder renamed *and* its meta.json edited after
    the run) get no folder (NaN): the report still counts them, under their method's name, and
    their drill-downs say why they are not drawn."""
    tr = trials_frame(df, metas)
    folder = {name: name for name in metas}
    folder.update({m.run_id: name for name, m in metas.items()})
    out = df.copy()
    out["label"], out["ok"], out["folder"] = tr["label"], tr["ok"], df["run_id"].map(folder)
    return out


def build_page(df: pd.DataFrame, metas: Mapping[str, RunMeta], request: PageRequest,
               assets: Assets | None = None) -> tuple[str, PageSummary]:
    """The page's text and what it holds."""
    assets = assets or Assets(mesh_files=frozenset(mesh_path_name(str(m)) for m in request.mesh_files))
    df = one_chunk(df)
    trials = page_trials(df, metas)
    tables = build_tables(df, metas)
    plots = plot_images(df, metas) if len(trials) else []
    viewers = build_viewers(trials, metas, assets, request.max_3d) if request.max_3d else []
    where = {(v.label, v.hand, v.object): v.anchor for group in viewers for v in group}
    pairs = _pairs(trials)
    drills = make_drills(trials, metas, assets, request, pairs)
    body = [
        f"<h1>ggn-bench report</h1><p>{len(metas)} runs, {len(trials)} trials.</p>",
        '<nav><a href="#runs">Runs</a><a href="#tables">Tables</a><a href="#plots">Plots</a>'
        '<a href="#objects">Objects</a><a href="#viewer">3-D grasps</a></nav>',
        "<h2>What was run</h2>", header_html(metas, request.runs),
        '<h2 id="tables">Tables</h2>', "".join(table_html(t) for t in tables),
        '<h2 id="plots">Plots</h2>',
        "".join(image(data, "image/png", name, _caption(name)) for name, data in plots) or "<p>No trials.</p>",
        objects_html(pairs, drills, where),
        viewers_html(viewers),
    ]
    scripts = ""
    if any(v.figure is not None for group in viewers for v in group):
        scripts = f"<script>{get_plotlyjs()}</script><script>{INIT_VIEWERS}</script>"
    text = ('<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
            '<meta name="viewport" content="width=device-width,initial-scale=1">'
            f"<title>ggn-bench report</title><style>{CSS}</style></head><body>"
            + "\n".join(body) + scripts + "</body></html>\n")
    summary = PageSummary(len(text.encode()), len(tables), len(plots), len(drills),
                          sum(d.image is not None for d in drills), sum(len(g) for g in viewers))
    return text, summary


def plot_images(df: pd.DataFrame, metas: Mapping[str, RunMeta]) -> list[tuple[str, bytes]]:
    """The report's figures (``--plots``), as ``(stem, PNG bytes)``."""
    with tempfile.TemporaryDirectory() as tmp:
        return [(p.stem, p.read_bytes()) for p in write_plots(df, metas, Path(tmp))]


def _caption(stem: str) -> str:
    if stem.startswith("sweep_"):
        return "Sweep " + stem.removeprefix("sweep_").replace("_", ": ", 1)
    return PLOT_CAPTIONS.get(stem, stem)


def _pairs(trials: pd.DataFrame) -> list[tuple[str, str, list[str]]]:
    """``(label, hand, objects best first)`` in the page's order, from one grouping of the
    trials (a filter per label would make the page's cost grow with runs x trials)."""
    rate = trials.groupby(["label", "hand", "object"], sort=False)["ok"].mean()
    objects: dict[tuple[str, str], list[str]] = {}
    for (label, hand, obj) in rate.index:
        objects.setdefault((label, hand), []).append(obj)
    rates = rate.to_dict()
    order = sorted(objects, key=lambda k: (label_sort_key(k[0]), hand_sort_key(k[1])))
    return [(label, hand, sorted(objects[(label, hand)], key=lambda o: (-rates[(label, hand, o)], o)))
            for label, hand in order]


def make_drills(trials: pd.DataFrame, metas: Mapping[str, RunMeta], assets: Assets,
                request: PageRequest, pairs: list[tuple[str, str, list[str]]]) -> list[Drill]:
    """Every (label, hand, object) drill-down of ``pairs`` (:func:`_pairs`); the first
    ``max_rendered`` get drawings."""
    rows_of = trials.groupby(["label", "hand", "object"], sort=False).indices
    drills, drawn = [], 0
    for label, hand, objects in pairs:
        for obj in objects:
            rows = trials.iloc[rows_of[(label, hand, obj)]]
            meta = meta_of(rows["folder"].iloc[0], metas)
            run = str(rows["folder" if meta is not None else "run_id"].iloc[0])
            drill = make_drill(rows, rows["ok"], label, run, meta)
            if request.renders and drawn < request.max_rendered:
                drill = draw(drill, rows, meta, assets, request.renders)
                drawn += drill.image is not None
            elif request.renders:
                drill = replace(drill, image_note="not drawn: --max-rendered reached")
            drills.append(drill)
    return drills


def objects_html(pairs: list[tuple[str, str, list[str]]], drills: list[Drill],
                 viewers: dict[tuple[str, str, str], str]) -> str:
    """Per (method, hand) the objects best first, each linking to its drill-down; then the drill-downs."""
    by_key = {(d.label, d.hand, d.object): d for d in drills}
    blocks = []
    for label, hand, objects in pairs:
        rows = []
        for obj in objects:
            d = by_key[(label, hand, obj)]
            rows.append(f'<tr><td class="k"><a href="#{d.anchor}">{esc(obj)}</a></td>'
                        f"{rate_html(d.successes, d.trials, 'td')}</tr>")
        blocks.append(f"<div><h3>{esc(label)} on {esc(hand)}</h3><table><thead><tr><th class=k>Object</th>"
                      f"<th>Success</th></tr></thead><tbody>{''.join(rows)}</tbody></table></div>")
    sections = "".join(drill_html(d, viewers.get((d.label, d.hand, d.object))) for d in drills)
    return ('<h2 id="objects">Objects per method and hand</h2><p class="note">Best first; an object opens '
            f'its drill-down (drawings, failure reasons).</p><div class="grid">{"".join(blocks)}</div>{sections}')


def drill_html(d: Drill, viewer: str | None) -> str:
    reasons = "".join(f'<tr><td class="k">{esc(r)}</td><td>{n}</td></tr>' for r, n in d.reasons)
    failed = d.failed.to_html(index=False, border=0, na_rep="-", classes="failed") if len(d.failed) else ""
    picture = (image(d.image, "image/jpeg", f"{d.label}: {d.hand} on {d.object}") if d.image is not None
               else f'<p class="note">{esc(d.image_note)}</p>')
    link = f' &middot; <a href="#{viewer}">3-D view</a>' if viewer else ""
    return (f'<section class="drill" id="{d.anchor}"><h3>{esc(d.label)}: {esc(d.hand)} on {esc(d.object)}</h3>'
            f"<p>Success {rate_html(d.successes, d.trials)}"
            f' &middot; run {esc(d.run)}{link} &middot; <a href="#objects">back</a></p>'
            + "".join(f'<p class="note">{esc(n)}</p>' for n in d.notes)
            + (f"<h3>Failure reasons</h3><table><tbody>{reasons}</tbody></table>" if reasons else "")
            + (f"<h3>Failed trials</h3>{failed}" if failed else "") + picture + "</section>")


def viewers_html(groups: list[list[Viewer]]) -> str:
    """Rows of viewers, one row per (hand, object), methods side by side."""
    rows = []
    for group in groups:
        figs = []
        for v in group:
            cls = "ok" if v.success else "fail"
            if v.figure is None:
                figs.append(f'<figure id="{v.anchor}"><p class="note">{esc(v.note)}</p>'
                            f'<figcaption class="{cls}">{esc(v.caption)}</figcaption></figure>')
                continue
            figs.append(f'<figure id="{v.anchor}"><div class="viewer" data-spec="{v.anchor}-data"></div>'
                        f'<figcaption class="{cls}">{esc(v.caption)}</figcaption></figure>'
                        + json_script(f"{v.anchor}-data", v.figure))
        rows.append(f"<h3>{esc(group[0].hand)} on {esc(group[0].object)}</h3><div class=\"pair\">{''.join(figs)}</div>")
    intro = ('<p class="note">Hand collision geometry posed on the object (decimated); drag to rotate, '
             "scroll to zoom. Green: success, red: failure.</p>")
    return f'<h2 id="viewer">3-D grasps</h2>{intro}' + ("".join(rows) or "<p>None embedded (--max-3d 0).</p>")

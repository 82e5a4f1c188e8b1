"""The page's markup: report tables with coloured success cells, images as data URIs, the header.

Everything is inlined (styles, images, scripts), so the file opens offline and can be mailed.
Drill-downs are sections hidden until their anchor is the URL's fragment (CSS ``:target``),
so a link opens one without any script.
"""

from __future__ import annotations

import base64
import html
import json
import re
from collections.abc import Mapping, Sequence
from pathlib import Path

from ggn_bench.report.labels import run_labels
from ggn_bench.report.table import Table, format_rate
from ggn_bench.stats import wilson_interval
from ggn_bench.store import RunMeta

RATE_CELL = re.compile(r"^(\d+(?:\.\d+)?) \((\d+)/(\d+)\)$")  # ``format_rate``: 86.05 (3442/4000)

CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:1.5em auto;max-width:1300px;
 padding:0 1em;color:#222}
h1{font-size:1.5em}h2{border-bottom:2px solid #ddd;padding-bottom:.2em;margin-top:1.8em}
h3{font-size:1.05em;margin:1.2em 0 .4em}
nav a{margin-right:1em}
table{border-collapse:collapse;margin:.3em 0 .6em;font-size:.9em}
td,th{padding:2px 8px;border-bottom:1px solid #ddd;text-align:right;white-space:nowrap}
th{background:#f3f3f3}.k{text-align:left}
td.rate{cursor:help}.iv{color:#555;font-size:.8em;margin-left:.4em}
.note{color:#555;font-size:.85em;margin:.1em 0}
figure{margin:.5em 0 1em}figure img{max-width:100%;border:1px solid #eee}
figcaption{font-size:.85em;color:#444;padding:0 .4em .3em}
.tw{overflow-x:auto}table.failed td:last-child,table.failed th:last-child{text-align:left}
.grid{display:flex;flex-wrap:wrap;gap:1.2em}.grid>div{flex:0 0 auto}
.drill{display:none;border:2px solid #888;border-radius:6px;padding:.2em 1em 1em;margin:1em 0}
.drill:target{display:block}
.pair{display:flex;flex-wrap:wrap;gap:1em;margin-bottom:1.2em}
.pair figure{flex:1 1 420px;margin:0;border:1px solid #ddd;border-radius:4px}
.viewer{width:100%;height:360px}
.ok{color:#1e7b3a}.fail{color:#b2322b}
"""


def esc(text: object) -> str:
    return html.escape(str(text), quote=True)


def rate_colour(rate: float) -> str:
    """Red (0 %) through yellow to green (100 %), light enough to read the text on it."""
    return f"hsl({120.0 * min(max(rate, 0.0), 1.0):.0f},60%,80%)"


def cell(text: str, key: bool) -> str:
    """A table cell; a success cell (``k/n``) is coloured by its rate, its interval on hover."""
    m = None if key else RATE_CELL.match(text)
    if m is None:
        return f'<td class="k">{esc(text)}</td>' if key else f"<td>{esc(text)}</td>"
    return rate_html(int(m.group(2)), int(m.group(3)), "td", text)


def rate_html(k: int, n: int, tag: str = "span", text: str | None = None) -> str:
    """``k/n`` as the report prints it, coloured by the rate, the 95% Wilson interval on hover."""
    text = format_rate(k, n) if text is None else text
    if not n:
        return f"<{tag}>{esc(text)}</{tag}>"
    lo, hi = wilson_interval(k, n)
    tip = f"95% Wilson interval {100 * lo:.1f}-{100 * hi:.1f} % ({k} of {n} trials)"
    return (f'<{tag} class="rate" style="background:{rate_colour(k / n)}" title="{esc(tip)}">'
            f"{esc(text)}</{tag}>")


def table_html(t: Table, anchor: str = "") -> str:
    ident = f' id="{anchor}"' if anchor else ""
    head = "".join(f'<th{" class=k" if i < t.key_columns else ""}>{esc(c)}</th>' for i, c in enumerate(t.columns))
    body = "".join("<tr>" + "".join(cell(v, i < t.key_columns) for i, v in enumerate(r)) + "</tr>" for r in t.rows)
    notes = "".join(f'<p class="note">{esc(n)}</p>' for n in t.notes)
    return (f'<h3{ident}>{esc(t.title)}</h3><div class="tw"><table><thead><tr>{head}</tr></thead>'
            f"<tbody>{body}</tbody></table></div>{notes}")


def data_uri(data: bytes, mime: str) -> str:
    return f"data:{mime};base64,{base64.b64encode(data).decode()}"


def image(data: bytes, mime: str, alt: str, caption: str = "") -> str:
    cap = f"<figcaption>{esc(caption)}</figcaption>" if caption else ""
    return f'<figure><img src="{data_uri(data, mime)}" alt="{esc(alt)}">{cap}</figure>'


def json_script(ident: str, value: object) -> str:
    """A JSON value in a ``<script type=application/json>`` (``</`` escaped so it cannot end it)."""
    text = json.dumps(value, separators=(",", ":")).replace("</", "<\\/")
    return f'<script type="application/json" id="{esc(ident)}">{text}</script>'


def header_html(metas: Mapping[str, RunMeta], runs: Sequence[Path]) -> str:
    """What was run: per run its method, version, options, seed, protocol and commit; then packages."""
    labels = run_labels(metas)
    path_of = {Path(r).name: str(r) for r in runs}
    rows = [[labels[name], m.method, m.method_version, _options(m), str(m.seed), str(m.grasps), m.protocol_hash,
             m.object_preset, _short_commit(m.git_commit), m.created[:16].replace("T", " ") or "-",
             path_of.get(name, name)]
            for name, m in sorted(metas.items(), key=lambda kv: labels[kv[0]])]
    runs_table = Table("Runs taken", ["Row label", "Method", "Version", "Options", "Seed", "Grasps/pair",
                                      "Protocol hash", "Object preset", "Commit", "Created", "Folder"],
                       rows, key_columns=11)  # text throughout: left-aligned, never coloured
    versions: dict[str, set[str]] = {}
    for m in metas.values():
        for pkg, ver in m.packages.items():
            versions.setdefault(pkg, set()).add(str(ver))
    pkg_table = Table("Package versions (from the runs' metadata)", ["Package", "Version"],
                      [[p, ", ".join(sorted(v))] for p, v in sorted(versions.items())])
    protocols = sorted({m.protocol_hash for m in metas.values()})
    note = (f'<p class="note">Protocol hash{"es" if len(protocols) > 1 else ""}: {esc(", ".join(protocols))}'
            f'{" (the runs were simulated under different protocols)" if len(protocols) > 1 else ""}.</p>')
    return table_html(runs_table, "runs") + note + table_html(pkg_table)


def _options(meta: RunMeta) -> str:
    return ", ".join(f"{k}={v}" for k, v in sorted(meta.options.items())) or "(defaults)"


def _short_commit(commit: str) -> str:
    """The first 12 hex digits, keeping a ``+dirty`` mark (the full hash is in meta.json)."""
    if not commit:
        return "-"
    sha, plus, rest = commit.partition("+")
    return sha[:12] + plus + rest

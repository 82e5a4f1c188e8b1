"""Output formats of the report: each format is one function in :data:`FORMATS`."""

from __future__ import annotations

import csv
import html
import io
import json
from collections.abc import Callable, Sequence

from ggn_bench.errors import GGNError
from ggn_bench.report.table import Table


def to_markdown(tables: Sequence[Table]) -> str:
    """GitHub-flavoured pipe tables, one ``###`` heading each."""
    out = []
    for t in tables:
        align = [":---" if i < t.key_columns else "---:" for i in range(len(t.columns))]
        lines = [f"### {t.title}", "", _md_row(t.columns), _md_row(align)]
        lines += [_md_row(r) for r in t.rows]
        lines += [""] + [f"- {n}" for n in t.notes] if t.notes else []
        out.append("\n".join(lines))
    return "\n\n".join(out) + "\n"


def _md_row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"

_LATEX_SPECIAL = {
    "\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
    "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}",
    "<": r"\textless{}", ">": r"\textgreater{}",
}


def latex_escape(text: str) -> str:
    return "".join(_LATEX_SPECIAL.get(c, c) for c in text)


def to_latex(tables: Sequence[Table]) -> str:
    """booktabs tables (``\\usepackage{booktabs}``), one ``table`` float each."""
    out = []
    for t in tables:
        spec = "l" * t.key_columns + "r" * (len(t.columns) - t.key_columns)
        lines = [r"\begin{table}[t]", r"\centering", rf"\caption{{{latex_escape(t.title)}}}",
                 rf"\begin{{tabular}}{{{spec}}}", r"\toprule",
                 " & ".join(latex_escape(c) for c in t.columns) + r" \\", r"\midrule"]
        lines += [" & ".join(latex_escape(c) for c in r) + r" \\" for r in t.rows]
        lines += [r"\bottomrule", r"\end{tabular}"]
        lines += [rf"\par\smallskip{{\footnotesize {latex_escape(n)}}}" for n in t.notes]
        lines.append(r"\end{table}")
        out.append("\n".join(lines))
    return "\n\n".join(out) + "\n"


def to_csv(tables: Sequence[Table]) -> str:
    """One section per table: ``# title`` and ``# note`` lines, then CSV; blank line between."""
    out = []
    for t in tables:
        buf = io.StringIO()
        buf.write(f"# {t.title}\n")
        buf.writelines(f"# {n}\n" for n in t.notes)
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(t.columns)
        writer.writerows(t.rows)
        out.append(buf.getvalue())
    return "\n".join(out)


def to_json(tables: Sequence[Table]) -> str:
    """A JSON list of ``{title, columns, rows, notes}``."""
    return json.dumps([t.as_dict() for t in tables], indent=2) + "\n"


def to_html(tables: Sequence[Table]) -> str:
    """A standalone HTML page with one ``<table>`` per table."""
    parts = ["<!DOCTYPE html>", '<html><head><meta charset="utf-8"><title>ggn-bench report</title>',
             "<style>table{border-collapse:collapse;margin-bottom:1em}td,th{padding:2px 8px;"
             "border-bottom:1px solid #ccc;text-align:right}.k{text-align:left}</style></head><body>"]
    for t in tables:
        cls = [' class="k"' if i < t.key_columns else "" for i in range(len(t.columns))]
        parts.append(f"<h3>{html.escape(t.title)}</h3><table>")
        parts.append("<tr>" + "".join(f"<th{c}>{html.escape(h)}</th>" for c, h in zip(cls, t.columns, strict=True))
                     + "</tr>")
        parts += ["<tr>" + "".join(f"<td{c}>{html.escape(v)}</td>" for c, v in zip(cls, r, strict=True)) + "</tr>"
                  for r in t.rows]
        parts.append("</table>")
        parts += [f"<p><small>{html.escape(n)}</small></p>" for n in t.notes]
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"

Formatter = Callable[[Sequence[Table]], str]

FORMATS: dict[str, Formatter] = {
    "md": to_markdown,
    "latex": to_latex,
    "csv": to_csv,
    "json": to_json,
    "html": to_html,
}


def format_tables(tables: Sequence[Table], fmt: str) -> str:
    """Render with the registered renderer for ``fmt`` (a key of :data:`FORMATS`)."""
    try:
        renderer = FORMATS[fmt]
    except KeyError:
        raise GGNError(f"{fmt}: unknown report format (choose from {', '.join(FORMATS)})") from None
    return renderer(tables)

"""The one way a matplotlib figure of this project becomes a PNG (report plots, render drawings).

* The Agg canvas, attached here: no pyplot, so no global backend is chosen on import.
* No ``Software`` entry in the PNG: the same figure gives the same bytes on every machine.
* Every text is drawn as written. Hand, object and method names come from users and foreign
  results folders, and matplotlib reads ``$...$`` in a text as mathtext: ``$\\frac$`` in a
  method name would make the whole report fail, and ``$x$`` would silently print as *x*.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.text import Text

PNG_METADATA = {"Software": None}


def save_png(fig: Figure, out_png: Path, dpi: int) -> Path:
    """Write ``fig`` to ``out_png`` (its folder created), every text literal; returns the path."""
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    for text in fig.findobj(Text):  # titles, labels, legends, tick labels made so far
        text.set_parse_math(False)
    with matplotlib.rc_context({"text.parse_math": False}):  # and the tick labels made while drawing
        fig.savefig(out_png, dpi=dpi, metadata=PNG_METADATA, format="png")
    return out_png

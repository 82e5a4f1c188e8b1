"""The HTML report page: ``ggn-bench report RUNS --format html``, one self-contained file.

It sits downstream of ``report`` (tables, plots, the counting rule) and ``render`` (grasp
drawings, the posed hand geometry): nothing in the package imports it but the CLI root,
which registers :func:`ggn_bench.page.build.write_page` as the report's html writer.

``assets`` loads hands and objects once, ``mesh`` decimates them for the 3-D viewer,
``viewer`` picks and builds the embedded plotly scenes, ``drill`` the per (method, hand,
object) drill-downs, ``html`` the markup, and ``build`` puts the page together.
"""

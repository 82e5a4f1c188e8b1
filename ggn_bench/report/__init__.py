"""Reading results: the report's tables, their formats, plots, sweeps, and the regression check.

Data flow: ``store.load_results`` -> ``frame.trials_frame`` (one counting rule) ->
``tables.build_tables`` (with ``compare`` and ``sweeps``) -> ``formats.format_tables``;
``plots`` draws the same frame and ``check`` compares two sets of runs. Nothing here imports
torch, the simulator or the generators: a report is rebuilt from committed results alone.
"""

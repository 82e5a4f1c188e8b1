"""Which runs a report reads: every run folder at any depth under the folders it is given.

A run folder is recognised by its ``meta.json`` (``store.load_meta`` reads it); the search
stops there, so a run's own ``chunks/`` are never walked. Hidden folders below the given ones
(``.cache``, ``.git``) are skipped; a hidden folder given by name (``.ci-results``) is read.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from ggn_bench.errors import GGNError

META_FILE = "meta.json"


def discover_runs(paths: Sequence[Path]) -> list[Path]:
    """The run folders under ``paths``, in argument order and then sorted, each once.

    A path that does not exist is an error naming it; a folder without runs adds none (the
    caller decides whether no runs at all is an error)."""
    found: list[Path] = []
    for p in map(Path, paths):
        if not p.exists():
            raise GGNError(f"{p}: no such results folder")
        found += _runs_under(p)
    unique: dict[Path, Path] = {}
    for run in found:
        unique.setdefault(run.resolve(), run)
    return list(unique.values())


def _runs_under(root: Path) -> list[Path]:
    if (root / META_FILE).is_file():
        return [root]
    if not root.is_dir():
        return []
    runs = []
    for folder, dirs, files in os.walk(root):
        if META_FILE in files and Path(folder) != root:
            runs.append(Path(folder))
            dirs[:] = []  # a run's chunks hold no runs
            continue
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
    return sorted(runs)


def describe_runs(runs: Sequence[Path], most: int = 8) -> str:
    """One line naming the runs a report took (the first ``most`` of them)."""
    names = [str(r) for r in runs]
    shown = ", ".join(names[:most]) + (f", ... ({len(names) - most} more)" if len(names) > most else "")
    return f"{len(names)} run{'s' if len(names) != 1 else ''}: {shown}"

"""How runs are named in the report: method labels, and what tells two runs of a method apart.

Hands are ordered and named by ``ggn_bench.hands.names`` (the paper's order, ``_wo_f<k>``).
"""

from __future__ import annotations

import json
import re
from collections import Counter, defaultdict
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

from ggn_bench.store import RunMeta

PENETRATION_LIMIT_MM = 5.0


def options_text(options: Mapping[str, object]) -> str:
    """A run's generator options as one line, ``key=json`` sorted by key ("" for none)."""
    return ", ".join(f"{k}={json.dumps(v, sort_keys=True)}" for k, v in sorted(options.items()))


def method_label(meta: RunMeta) -> str:
    """``method [key=value, ...]``: a run named by what defines its row (options only if any)."""
    return f"{meta.method} [{options_text(meta.options)}]" if meta.options else meta.method


# What tells apart two runs of one method, in the order it is shown in their labels, and
# whether only the runs that differ from most say it: a version is named only where it is not
# the one most runs share (another checkpoint, say), so a K sweep reads "steps=2", not
# "1+e0de446cba07, steps=2".
_DISTINGUISHERS: tuple[tuple[Callable[[RunMeta], str], bool], ...] = (
    (lambda m: m.method_version, True),
    (lambda m: options_text(m.options) or "default options", False),
    (lambda m: f"seed {m.seed}", False),
    (lambda m: f"{m.grasps} grasps", False),
    (lambda m: f"protocol {m.protocol_hash}", False),
    (lambda m: f"{m.sim_backend} backend", False),  # only shown with --mix-backends
)


def _most_common(values: Sequence[str]) -> str | None:
    """The value more runs share than any other, or ``None`` on a tie."""
    ranked = Counter(values).most_common(2)
    return ranked[0][0] if len(ranked) == 1 or ranked[0][1] > ranked[1][1] else None


def run_labels(metas: Mapping[str, RunMeta]) -> dict[str, str]:
    """Row label per run: the method name, plus what differs when two runs share a method."""
    by_method: dict[str, list[str]] = defaultdict(list)
    for rid in sorted(metas):
        by_method[metas[rid].method].append(rid)
    labels: dict[str, str] = {}
    for method, rids in by_method.items():
        parts: dict[str, list[str]] = {rid: [] for rid in rids}
        for describe, odd_ones_only in _DISTINGUISHERS if len(rids) > 1 else ():
            values = {rid: describe(metas[rid]) for rid in rids}
            if len(set(values.values())) > 1:
                usual = _most_common(list(values.values())) if odd_ones_only else None
                for rid in rids:
                    if values[rid] != usual:
                        parts[rid].append(values[rid])
        for rid in rids:
            labels[rid] = f"{method} [{', '.join(parts[rid])}]" if parts[rid] else method
    seen: dict[str, int] = defaultdict(int)
    for label in labels.values():
        seen[label] += 1
    return {rid: (f"{lab} ({rid})" if seen[lab] > 1 else lab) for rid, lab in labels.items()}


def label_sort_key(label: str) -> list[tuple[int, object]]:
    """Numbers inside a label compare as numbers: ``steps=2`` before ``steps=10``."""
    return [(1, int(part)) if part.isdigit() else (0, part) for part in re.split(r"(\d+)", label)]


def describe_runs(runs: Sequence[Path], most: int = 8) -> str:
    """One line naming the runs a report took (the first ``most`` of them)."""
    names = [str(r) for r in runs]
    shown = ", ".join(names[:most]) + (f", ... ({len(names) - most} more)" if len(names) > most else "")
    return f"{len(names)} run{'s' if len(names) != 1 else ''}: {shown}"

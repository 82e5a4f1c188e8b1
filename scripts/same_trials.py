"""Exit 1 unless two runs hold the same trials to the last bit (wall-clock columns aside).

CI runs one small grid twice on its machine and calls this: PhysX is bit-identical on one
machine, so any difference is a determinism bug (a trial depending on the one before it, on
the worker count, on the grid order), not the machine. Usage: same_trials.py RUN_A RUN_B
"""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd

from ggn_bench.store import find_run, read_chunks

WALL_CLOCK = ["seconds_per_grasp", "sim_seconds", "run_id"]
KEY = ["hand", "object", "grasp_index"]


def main(a: str, b: str) -> int:
    rows = [read_chunks(find_run(Path(p))).drop(columns=WALL_CLOCK).sort_values(KEY).reset_index(drop=True)
            for p in (a, b)]
    if len(rows[0]) == 0 or list(rows[0][KEY].itertuples(index=False)) != list(rows[1][KEY].itertuples(index=False)):
        print(f"FAILED: {a} and {b} hold different trials ({len(rows[0])} and {len(rows[1])} rows)")
        return 1
    differ = [(i, col) for col in rows[0].columns for i in range(len(rows[0]))
              if not _same(rows[0].at[i, col], rows[1].at[i, col])]
    for i, col in differ[:10]:
        print(f"  DIFFERS {' x '.join(str(rows[0].at[i, k]) for k in KEY)}: "
              f"{col} {rows[0].at[i, col]!r} vs {rows[1].at[i, col]!r}")
    print(f"{len(rows[0])} trials, {len({i for i, _ in differ})} differ: "
          f"{'FAILED' if differ else 'PASSED (bit-identical)'}")
    return 1 if differ else 0


def _same(x, y) -> bool:
    if isinstance(x, list | tuple) or hasattr(x, "__len__") and not isinstance(x, str):
        return len(x) == len(y) and all(_same(u, v) for u, v in zip(x, y))
    if pd.isna(x) and pd.isna(y):
        return True
    return x == y


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    sys.exit(main(sys.argv[1], sys.argv[2]))

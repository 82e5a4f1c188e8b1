"""How the report's cost grows with the number of runs: N small synthetic runs, timed as
``ggn-bench report`` (Markdown) and ``report --format html --renders 0 --max-3d 0`` (the page
without drawings or 3-D viewers, whose cost is per drawing, not per run).

Each run is a real results run written through the store (``open_run``, ``write_chunk``):
one of ten methods with its own ``steps`` option (so every run is its own table row and
drill-downs, as in a sweep), one hand on two proc40 objects, ``--grasps`` trials each. The
runs are made once per N (not timed) and the report is run as a subprocess, imports included,
as a user runs it. At N=10 the whole script takes about half a minute, so CI can run it.

    python scripts/bench_report_scale.py --sizes 10,100,1000
    python scripts/bench_report_scale.py --sizes 10 --profile html   # cProfile, top 25 by cumulative time
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import tempfile
import time
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

HAND = "allegro"
OBJECTS = ("proc40/cube_medium", "proc40/sphere_medium")
METHODS = 10
FORMATS = ("md", "html")


@dataclass(frozen=True)
class Timing:
    """One report of N runs: its format, wall seconds and exit code."""

    runs: int
    format: str
    seconds: float
    code: int


def make_runs(root: Path, n: int, grasps: int) -> list[Path]:
    """``n`` runs under ``root``, written through the store as ``ggn-bench run`` writes them."""
    from ggn_bench.store import TRIAL_SCHEMA, RunMeta, open_run

    paths = []
    for i in range(n):
        method, steps = f"method{i % METHODS}", i // METHODS + 1
        meta = RunMeta(method=method, method_version="1", options={"steps": steps}, protocol={"threshold_m": 0.02},
                       protocol_hash="p0", seed=0, grasps=grasps, resolved_options={"steps": steps})
        run = open_run(root, meta)
        rng = np.random.default_rng([zlib.crc32(method.encode()), steps])
        for obj in OBJECTS:
            quat = rng.normal(size=(grasps, 4))
            quat /= np.linalg.norm(quat, axis=1, keepdims=True)
            ok = rng.random(grasps) < 0.6
            rows = pd.DataFrame({
                "run_id": run.run_id, "method": method, "hand": HAND, "hand_hash": "h", "object": obj,
                "object_hash": "o", "protocol_hash": "p0", "seed": 0, "grasp_index": np.arange(grasps),
                "palm_pose": [[*rng.normal(0, 0.05, 3), *q] for q in quat],
                "q": [list(rng.normal(0, 0.3, 16)) for _ in range(grasps)],
                "seconds_per_grasp": 0.01, "success": ok, "final_displacement_m": np.where(ok, 0.0, 0.1),
                "squeeze_displacement_m": 0.0, "penetration_mm": rng.uniform(0, 4, grasps), "contact_links": 3,
                "sim_seconds": 0.1, "failure": None, "sim_backend": "sapien", "stopped_at_step": None,
            }, columns=TRIAL_SCHEMA.names)
            run.write_chunk(HAND, obj, rows)
        paths.append(run.path)
    return paths


def report_args(root: Path, fmt: str, out: Path) -> list[str]:
    args = ["report", str(root), "--out", str(out / f"report.{fmt}")]
    return args + (["--format", "html", "--renders", "0", "--max-3d", "0"] if fmt == "html" else [])


def time_report(root: Path, fmt: str, out: Path, n: int) -> Timing:
    """Wall time of ``ggn-bench report`` on ``root`` in a fresh interpreter."""
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "ggn_bench.cli", *report_args(root, fmt, out)],
                          capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    if done.returncode:
        print(f"report of {n} runs ({fmt}) failed:\n{done.stderr[-2000:]}", file=sys.stderr)
    return Timing(n, fmt, seconds, done.returncode)


def profile(root: Path, fmt: str, out: Path, top: int = 25) -> None:
    """cProfile of one report in this process, the ``top`` functions by cumulative time."""
    import cProfile
    import pstats

    from ggn_bench.cli import main

    prof = cProfile.Profile()
    prof.enable()
    try:
        main(report_args(root, fmt, out))
    except SystemExit:
        pass
    prof.disable()
    pstats.Stats(prof, stream=sys.stderr).sort_stats("cumulative").print_stats(top)


def table(timings: list[Timing]) -> str:
    """Markdown: seconds per N and format, and the growth from the previous N (1.0: linear)."""
    by = {(t.runs, t.format): t for t in timings}
    sizes = sorted({t.runs for t in timings})
    formats = [f for f in FORMATS if any(t.format == f for t in timings)]
    head = "| runs | " + " | ".join(f"{f} s | {f} growth / linear" for f in formats) + " |"
    lines = [head, "|" + " ---: |" * (1 + 2 * len(formats))]
    for i, n in enumerate(sizes):
        cells = [str(n)]
        for f in formats:
            t = by.get((n, f))
            cells.append("-" if t is None else f"{t.seconds:.1f}" + (" (failed)" if t.code else ""))
            prev = by.get((sizes[i - 1], f)) if i else None
            growth = (t.seconds / prev.seconds) / (n / prev.runs) if t and prev else math.nan
            cells.append("-" if math.isnan(growth) else f"{growth:.2f}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="10,100,1000", help="Comma list of run counts N.")
    ap.add_argument("--formats", default=",".join(FORMATS), help="Comma list of md, html.")
    ap.add_argument("--grasps", type=int, default=4, help="Trials per (hand, object) of each run.")
    ap.add_argument("--keep", type=Path, help="Make the runs here (kept) instead of in a temporary folder.")
    ap.add_argument("--profile", choices=FORMATS, help="Also profile this format at every N (in-process).")
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    formats = [f for f in args.formats.split(",") if f]
    if unknown := sorted(set(formats) - set(FORMATS)):
        ap.error(f"--formats: unknown {', '.join(unknown)} (choose from {', '.join(FORMATS)})")
    timings = []
    with tempfile.TemporaryDirectory() as tmp:
        base = args.keep or Path(tmp)
        for n in sizes:
            root, out = base / f"runs{n}", base / f"out{n}"
            out.mkdir(parents=True, exist_ok=True)
            t0 = time.perf_counter()
            if not root.is_dir():
                make_runs(root, n, args.grasps)
            print(f"{n} runs in {root} ({time.perf_counter() - t0:.1f} s to make)", file=sys.stderr)
            for fmt in formats:
                timings.append(time_report(root, fmt, out, n))
                print(f"  {fmt}: {timings[-1].seconds:.1f} s", file=sys.stderr)
            if args.profile:
                profile(root, args.profile, out)
    print(table(timings))
    if any(t.code for t in timings):
        sys.exit(1)


if __name__ == "__main__":
    main()

"""A shared check: every grasp a synthesis test stored re-simulates to success in the full protocol.

Same machine, same process as the synthesis, so the outcome is bit-identical (no margin needed).
"""

from __future__ import annotations

from pathlib import Path

from ggn_bench.bench.run import RunConfig, run_benchmark


def assert_every_grasp_replays(dataset: Path, hand: str, obj: str, grasps: int, out: Path) -> None:
    s = run_benchmark(RunConfig(method="replay", options={"path": str(dataset)}, hands=(hand,), objects=(obj,),
                                grasps=grasps, out=out))
    assert s.trials == grasps and s.successes == grasps

"""Print the benchmarks' derived figures (trials/s, ms per grasp, ...) as one table."""

from __future__ import annotations


def pytest_terminal_summary(terminalreporter):
    bs = getattr(terminalreporter.config, "_benchmarksession", None)
    if bs is None or bs.disabled:
        return
    rows = []
    for bench in bs.benchmarks:
        extra = dict(bench.extra_info)
        if bench.stats is not None:
            extra.setdefault("mean_ms", round(bench.stats.mean * 1000, 3))
            extra.setdefault("median_ms", round(bench.stats.median * 1000, 3))
        rows.append((bench.name, extra))
    if not rows:
        return
    keys = sorted({k for _, e in rows for k in e})
    terminalreporter.section("benchmark figures")
    terminalreporter.write_line(" | ".join(["benchmark", *keys]))
    for name, extra in rows:
        terminalreporter.write_line(" | ".join([name, *(str(extra.get(k, "")) for k in keys)]))

"""scripts/lib/stretch.sh, the committed stretches of the multi-session reports: a run shared with
another report is packed back into that report's archives (one committed home per run), the
report's own runs into its own, unpacking restores both, and a stretch whose time is over runs
nothing and says so."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from ggn_bench.archive import archive_path, pack_run, read_archive
from tests.report.test_report import make_run

ROOT = Path(__file__).resolve().parents[1]
SHARED_PAIRS = {("allegro", "proc40/obj0"): (1, 2)}
OWN_PAIRS = {("shadow", "proc40/obj0"): (2, 2)}


def stretch(tmp_path: Path, script: str, **env: str) -> subprocess.CompletedProcess:
    """``script`` run by bash after sourcing the library, with ggn-bench of this interpreter."""
    variables = {"RUNS": str(tmp_path / "runs"), "ARCHIVES": str(tmp_path / "own"), "WORKERS": "1",
                 "OBJECTS": "proc40:1", "REPORT": str(tmp_path / "report"), **env}
    path = f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"
    return subprocess.run(["bash", "-c", f"set -euo pipefail; . scripts/lib/stretch.sh; {script}"], cwd=ROOT,
                          env={**os.environ, "PATH": path, **variables}, capture_output=True, text=True, timeout=300)


@pytest.fixture
def runs(tmp_path: Path) -> tuple[Path, Path]:
    """A heuristic run already committed in another report (one pair there, two here) and a run of
    this report's own."""
    shared = make_run(tmp_path / "runs" / "bench40", SHARED_PAIRS | {("barrett", "proc40/obj0"): (0, 2)},
                      method="heuristic")
    pack_run(make_run(tmp_path / "before", SHARED_PAIRS, method="heuristic"),
             archive_path(tmp_path / "shared" / "bench40", shared.name))
    own = make_run(tmp_path / "runs" / "bench40", OWN_PAIRS, method="ggn")
    return shared, own


def test_a_shared_run_is_packed_into_its_home_and_the_own_run_into_the_reports(
        tmp_path: Path, runs: tuple[Path, Path]) -> None:
    shared, own = runs
    done = stretch(tmp_path, "stretch_pack bench40", SHARED_ARCHIVES=str(tmp_path / "shared"))
    assert done.returncode == 0, done.stderr
    _, rows = read_archive(archive_path(tmp_path / "shared" / "bench40", shared.name))
    assert len(rows) == 4  # both pairs now, in the other report's archive
    assert sorted(p.name for p in (tmp_path / "own" / "bench40").iterdir()) == [f"{own.name}.run.parquet"]


def test_without_shared_archives_every_run_is_the_reports_own(tmp_path: Path, runs: tuple[Path, Path]) -> None:
    done = stretch(tmp_path, "stretch_pack bench40")
    assert done.returncode == 0, done.stderr
    assert len(list((tmp_path / "own" / "bench40").iterdir())) == 2


def test_unpacking_restores_the_runs_of_both_homes(tmp_path: Path, runs: tuple[Path, Path]) -> None:
    shared, own = runs
    assert stretch(tmp_path, "stretch_pack bench40", SHARED_ARCHIVES=str(tmp_path / "shared")).returncode == 0
    fresh = tmp_path / "fresh"
    done = stretch(tmp_path, "stretch_unpack bench40", RUNS=str(fresh), SHARED_ARCHIVES=str(tmp_path / "shared"))
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in (fresh / "bench40").iterdir()) == sorted([shared.name, own.name])


def test_a_stretch_whose_time_is_over_runs_nothing(tmp_path: Path) -> None:
    done = stretch(tmp_path, 'STRETCH_END=$(( $(date +%s) - 1 )); rc=0; '
                   'stretch_run bench40 barrett heuristic 1 || rc=$?; echo "rc=$rc over=$TIME_OVER"', MINUTES="5")
    assert done.stdout.strip() == "rc=1 over=1", done.stderr
    assert not (tmp_path / "runs").exists()


def test_a_part_without_runs_is_not_reported(tmp_path: Path, runs: tuple[Path, Path]) -> None:
    (tmp_path / "runs" / "leap").mkdir(parents=True)  # made, nothing run in it yet
    done = stretch(tmp_path, "stretch_report bench40 leap")
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "report" / "bench40.md").is_file() and not (tmp_path / "report" / "leap.md").exists()


def fake_ggn_bench(tmp_path: Path) -> Path:
    """A `ggn-bench` that writes one pair into the run named by FAKE_RUN (run) and logs where each
    run is packed (pack), so the script's bookkeeping is tested without simulating."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    script = bin_dir / "ggn-bench"
    script.write_text("""#!/usr/bin/env bash
set -euo pipefail
cmd="$1"; shift
if [[ "$cmd" == run ]]; then
  while (( $# )); do [[ "$1" == --out ]] && out="$2"; shift; done
  mkdir -p "$out/$FAKE_RUN/chunks/allegro" && echo '{}' > "$out/$FAKE_RUN/meta.json"
  touch "$out/$FAKE_RUN/chunks/allegro/proc40~obj0.parquet"
elif [[ "$cmd" == pack ]]; then
  echo "$(basename "$1") -> $3" >> "$PACK_LOG"
fi
""")
    script.chmod(0o755)
    return bin_dir


def test_a_row_marked_shared_packs_its_new_run_into_the_shared_archives(tmp_path: Path) -> None:
    bin_dir, log = fake_ggn_bench(tmp_path), tmp_path / "packs.log"
    script = ("FAKE_RUN=heuristic-new STRETCH_SHARED=1 stretch_run bench40 allegro heuristic 1; "
              "FAKE_RUN=ggn-own stretch_run bench40 allegro ggn 1")
    done = stretch(tmp_path, f'PATH="{bin_dir}:$PATH"; {script}', SHARED_ARCHIVES=str(tmp_path / "shared"),
                   PACK_LOG=str(log))
    assert done.returncode == 0, done.stderr
    packs = log.read_text().splitlines()
    # the second row packs every run of the part again: the shared one stays in its home
    assert packs == [f"heuristic-new -> {tmp_path / 'shared' / 'bench40'}",
                     f"ggn-own -> {tmp_path / 'own' / 'bench40'}",
                     f"heuristic-new -> {tmp_path / 'shared' / 'bench40'}"]

"""Issue 38: a training log whose last line a kill cut short (``log.jsonl``) does not stop a
resume; it is dropped with a warning. Damage elsewhere is one error naming the file and line."""

from __future__ import annotations

import pytest

from ggn_bench.errors import GGNError
from ggn_bench.training.config import RunConfig
from ggn_bench.training.log import append_record, read_log
from tests.training.fixture import TOTAL_STEPS, trainer

TORN = '{"step": 3, "total": 0.'


def test_a_torn_last_line_is_dropped_with_a_warning(tmp_path, capsys):
    log = tmp_path / "log.jsonl"
    log.write_text('{"step": 1, "total": 2.0}\n{"step": 2, "total": 1.5}\n' + TORN)
    assert [r["step"] for r in read_log(log)] == [1, 2]
    assert f"{log}: dropped a torn last line" in capsys.readouterr().err
    append_record(log, {"step": 3, "total": 1.0})  # the next record starts a line of its own
    assert log.read_text().splitlines()[-1] == '{"step": 3, "total": 1.0}'
    assert [r["step"] for r in read_log(log)] == [1, 2, 3]
    assert capsys.readouterr().err.count("dropped a torn") == 1  # cut once, on the append


def test_a_damaged_line_before_the_last_is_an_error_naming_file_and_line(tmp_path):
    log = tmp_path / "log.jsonl"
    log.write_text('{"step": 1}\n' + TORN + '\n{"step": 3}\n')
    with pytest.raises(GGNError, match=rf"^{log}:2: not a training log record"):
        read_log(log)


def test_a_resume_after_a_kill_mid_append_finishes(tmp_path, capsys):
    state = tmp_path / "state"
    trainer("graspgraphnet", state).run(until=2)
    log = state / "log.jsonl"
    log.write_text(log.read_text() + TORN)  # killed while appending the next record
    trainer("graspgraphnet", state).run()  # the committed state: it continues
    rows = read_log(log)
    assert rows[-1]["step"] == TOTAL_STEPS["graspgraphnet"]
    assert TORN not in log.read_text()
    assert "dropped a torn last line" in capsys.readouterr().err


@pytest.mark.parametrize("minutes", [-3.0, float("nan"), float("inf")])
def test_max_minutes_must_be_a_number_not_below_zero(minutes):
    with pytest.raises(GGNError, match=r"--max-minutes must be a number >= 0 \(minutes\), got"):
        RunConfig(max_minutes=minutes)
    assert RunConfig(max_minutes=0.0).max_minutes == 0.0  # stop after the first step

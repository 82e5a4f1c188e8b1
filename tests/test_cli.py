"""The command line imports only the command it runs, and still lists everything for --help."""

from __future__ import annotations

import subprocess
import sys

from ggn_bench.cli import COMMAND_GROUPS, COMMANDS, build_app, invoked_command


def test_invoked_command_is_the_first_word_that_names_one() -> None:
    assert invoked_command(["report", "results/x", "--out", "run"]) == "report"
    assert invoked_command(["hands", "list"]) == "hands"
    assert invoked_command(["--help"]) is None
    assert invoked_command(["repot"]) is None  # a typo gets the whole CLI and its suggestions
    assert invoked_command([]) is None


def test_every_command_and_group_is_registered_once() -> None:
    app = build_app()
    names = [c.name for c in app.registered_commands] + [g.name for g in app.registered_groups]
    assert sorted(names) == sorted([*COMMANDS, *COMMAND_GROUPS, "version"])
    only = build_app("report")
    assert [c.name for c in only.registered_commands] == ["report", "version"] and not only.registered_groups


def test_report_does_not_import_torch_or_the_simulator() -> None:
    code = ("import sys\nfrom ggn_bench.cli import main\n"
            "try:\n    main(['report', '--help'])\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in ('torch', 'sapien', 'trimesh') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "Usage: ggn-bench report" in out
    assert out.strip().splitlines()[-1] == "[]"

"""One way for tests to run the CLI in-process: (exit code, stdout, stderr)."""

from __future__ import annotations

from ggn_bench.cli import main


def cli(capsys, *args: str) -> tuple[int, str, str]:
    try:
        main(list(args))
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    cap = capsys.readouterr()
    return code, cap.out, cap.err

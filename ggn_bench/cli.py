"""The ``ggn-bench`` command line: thin wrappers that parse, call library functions and print.

Each command group lives next to the code it drives (``ggn_bench/<area>/cli.py`` exposes a
``typer.Typer`` called ``app``) and is mounted here by name, so adding a group is one line.
The ``train`` group (``ggn_bench/training/cli.py``) gathers its trainers (GraspGraphNet, the
baselines, third parties) through the ``ggn_bench.trainers`` entry points when it is built.
"""

from __future__ import annotations

import importlib
import sys

import typer
from rich.console import Console
from rich.markup import escape

from ggn_bench import __version__
from ggn_bench.errors import GGNError

# group name -> module holding ``app``
COMMAND_GROUPS: dict[str, str] = {
    "hands": "ggn_bench.hands.cli",
    "objects": "ggn_bench.objects.cli",
    "data": "ggn_bench.data.cli",
    "train": "ggn_bench.training.cli",
}

# top-level command name -> "module:function"
COMMANDS: dict[str, str] = {
    "run": "ggn_bench.bench.cli:run_command",
    "methods": "ggn_bench.bench.cli:methods_command",
    "report": "ggn_bench.report.cli:report_command",
    "check": "ggn_bench.report.cli:check_command",
    "verify": "ggn_bench.bench.cli:verify_command",
    "pack": "ggn_bench.bench.cli:pack_command",
    "unpack": "ggn_bench.bench.cli:unpack_command",
    "render": "ggn_bench.render.cli:render_command",
    "metrics": "ggn_bench.metrics.cli:metrics_command",
}


def version_cmd() -> None:
    """Print the package version."""
    print(__version__)


def build_app(only: str | None = None) -> typer.Typer:
    """The command line, or only the command or group ``only`` (plus ``version``).

    Importing every command costs about 6 s (torch, trimesh, SAPIEN); ``ggn-bench report``
    needs none of that, so :func:`main` imports just the command it was given.
    """
    app = typer.Typer(
        name="ggn-bench",
        help="Benchmark for multi-embodiment dexterous grasp generation.",
        no_args_is_help=True,
        add_completion=False,
        pretty_exceptions_enable=False,
    )
    for name, module in COMMAND_GROUPS.items():
        if only in (None, name):
            app.add_typer(importlib.import_module(module).app, name=name)
    for name, target in COMMANDS.items():
        if only in (None, name):
            module, _, function = target.partition(":")
            app.command(name)(getattr(importlib.import_module(module), function))
            if name == "report":
                mount_page(importlib.import_module(module))
    app.command("version")(version_cmd)
    return app


def mount_page(report_cli) -> None:
    """``report --format html`` writes the whole page of ``ggn_bench.page`` (renderings, 3-D
    viewers). The page sits downstream of report and render, so the report cannot import it;
    it is registered here and imported only when a page is asked for (md/csv load no torch)."""

    def write_page(df, metas, request) -> str:
        from ggn_bench.page.build import write_page as write

        return write(df, metas, request)

    report_cli.PAGE_WRITERS["html"] = write_page


def __getattr__(name: str) -> typer.Typer:
    """``from ggn_bench.cli import app``: the whole command line."""
    if name == "app":
        return build_app()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def invoked_command(argv: list[str]) -> str | None:
    """The command or group ``argv`` names, if it is one; otherwise ``None`` (the whole CLI,
    so that ``--help`` lists everything and a typo is answered with the real names)."""
    first = next((a for a in argv if not a.startswith("-")), None)
    return first if first in COMMANDS or first in COMMAND_GROUPS else None


_err = Console(stderr=True, highlight=False)


def os_error_message(exc: OSError) -> str:
    """One line for a failed file operation: the file(s), the reason, and a hint for the usual ones."""
    where = " -> ".join(str(f) for f in (exc.filename, exc.filename2) if f is not None)
    reason = exc.strerror or str(exc)
    hint = {28: "; free some space (results already written are intact) and rerun to resume",
            13: "; choose a folder you can write to (--out, --plots, GGN_BENCH_CACHE)",
            30: "; choose a folder on a writable file system (--out, --plots, GGN_BENCH_CACHE)"}.get(exc.errno or 0, "")
    return f"{where}: {reason}{hint}" if where else f"{reason}{hint}"


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point: user errors become one line on stderr and exit code 2."""
    try:
        # outside standalone mode click *returns* the code of a typer.Exit instead of exiting
        args = sys.argv[1:] if argv is None else argv
        code = build_app(invoked_command(args))(args=args, prog_name="ggn-bench", standalone_mode=False)
    except GGNError as exc:
        _err.print(f"[bold red]error:[/] {escape(str(exc))}", soft_wrap=True)
        sys.exit(exc.exit_code)
    except OSError as exc:
        # an unwritable, read-only or full output folder, a cache on a full disk: the data
        # already written is intact (every write is atomic), so say which file and why
        _err.print(f"[bold red]error:[/] {escape(os_error_message(exc))}", soft_wrap=True)
        sys.exit(2)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except typer.Abort:
        _err.print("aborted")
        sys.exit(130)
    except Exception as exc:
        # Usage errors (unknown option, bad value) arrive here in non-standalone mode. typer
        # vendors its own click, so match the interface rather than a class.
        if callable(getattr(exc, "show", None)) and isinstance(getattr(exc, "exit_code", None), int):
            exc.show()
            sys.exit(exc.exit_code)
        raise
    if isinstance(code, int) and code:
        sys.exit(code)


if __name__ == "__main__":
    main()

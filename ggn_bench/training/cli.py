"""``ggn-bench train``: one command per learned method, each registered through the
``ggn_bench.trainers`` entry points (GraspGraphNet's as well as the baselines' and a third
party's), and ``train finish``, which ends a committed run (docs/training.md).

Torch-free at import: the group lists its commands without loading a model.
"""

from __future__ import annotations

from importlib.metadata import entry_points
from pathlib import Path
from typing import Annotated

import typer

from ggn_bench.errors import GGNError

TRAINER_ENTRY_POINT_GROUP = "ggn_bench.trainers"

app = typer.Typer(no_args_is_help=True, help="Train learned methods.")


def trainer_entry_points() -> dict:
    return {ep.name: ep for ep in sorted(entry_points(group=TRAINER_ENTRY_POINT_GROUP), key=lambda e: e.name)}


def mount_trainers(group: typer.Typer) -> None:
    """Add every ``ggn_bench.trainers`` entry point to ``group`` as a command of its name (once;
    a name the group already has is kept). A plug-in that fails to import becomes a command that
    says so when run, rather than breaking the whole command line."""
    have = {c.name for c in group.registered_commands}
    for name, ep in trainer_entry_points().items():
        if name in have:
            continue
        try:
            command = ep.load()
        except (ImportError, AttributeError) as exc:
            command = _broken_trainer(name, ep.value, exc)
        group.command(name)(command)
        have.add(name)


def _broken_trainer(name: str, target: str, exc: Exception):
    message = f"trainer '{name}': cannot import {target} ({exc})"

    def broken() -> None:
        raise GGNError(message)

    broken.__doc__ = f"(unavailable: cannot import {target})"
    return broken


def shipped_checkpoint_of(method: str) -> Path:
    """Where ``method`` ships its checkpoint: the ``shipped_checkpoint`` of its train command."""
    ep = trainer_entry_points().get(method)
    shipped = getattr(ep.load(), "shipped_checkpoint", None) if ep is not None else None
    if shipped is None:
        raise GGNError(f"trainer '{method}' names no shipped checkpoint; pass --to PATH")
    return Path(shipped)


@app.command("finish")
def finish_command(
    state_dir: Annotated[Path, typer.Argument(help="A run's --state-dir (training-state/<method>/<run>).")],
    to: Annotated[Path | None, typer.Option("--to", help=(
        "Write the model here (default: the method's shipped checkpoint)."))] = None,
    keep: Annotated[bool, typer.Option("--keep", help="Leave the state folder in place.")] = False,
) -> None:
    """End a committed run: its best.pt (else last.pt), without optimiser state, becomes the
    method's shipped checkpoint, and the state folder is removed."""
    import json

    from rich.console import Console

    from ggn_bench.training.state import finish_state

    config = state_dir / "config.json"
    if to is None:
        if not config.is_file():
            raise GGNError(f"{state_dir}: no config.json (not a training state folder); pass --to PATH")
        to = shipped_checkpoint_of(json.loads(config.read_text()).get("method", ""))
    dest = finish_state(state_dir, to, keep)
    Console(stderr=True, highlight=False).print(f"wrote {dest}" + ("" if keep else f"; removed {state_dir}"))


mount_trainers(app)

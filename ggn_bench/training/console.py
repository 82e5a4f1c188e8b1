"""The console side of a training command: the opening line (size, data, where), a progress
line per log record (the method's own wording), and the closing line (done, or how to go on)."""

from __future__ import annotations

from collections.abc import Callable

from rich.console import Console


def progress_lines(formats: dict[str, str]) -> Callable[[Console, dict], None]:
    """A progress printer: each record is written with the format of the first key of
    ``formats`` it has (``""``: any record), filled from the record's values."""
    def show(console: Console, rec: dict) -> None:
        fmt = next((f for key, f in formats.items() if not key or key in rec), None)
        if fmt is not None:
            console.print(fmt.format(**rec))
    return show


def run_and_report(trainer, resume: bool, show: Callable[[Console, dict], None], title: str):
    """Run ``trainer`` (a :class:`~ggn_bench.training.loop.Trainer`) and say what happened."""
    console = Console(stderr=True, highlight=False)
    data = trainer.data
    console.print(f"{title}: {trainer.num_parameters / 1e6:.2f} M parameters; data {data.hash} "
                  f"({data.num_grasps} grasps, {len(data.objects)} objects, hands {', '.join(trainer.train_hands)}); "
                  f"out {trainer.paths.out}" + (f"; state {trainer.paths.state}" if trainer.paths.committed else ""))
    res = trainer.run(resume=resume, progress=lambda rec: show(console, rec))
    again = "rerun the same command to continue" if trainer.paths.committed else "rerun with --resume to continue"
    state = f"stopped; {again}" if res.stopped_early else "done"
    console.print(f"{state} at step {res.step}/{trainer.total_steps}; checkpoint {trainer.paths.last}, "
                  f"model {trainer.paths.model}"
                  + (f", best {trainer.paths.best}" if trainer.paths.best.is_file() else ""))
    return res

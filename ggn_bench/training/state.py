"""Where a run keeps what: its resumable state (``last.pt``, ``best.pt``, ``config.json``,
``data.json``, ``log.jsonl``) in the run folder, or with ``--state-dir`` in a folder that is
committed, so the next stretch resumes from a fresh clone; the refusals of a resume; and the end
of a committed run, its best model exported to the method's shipped checkpoint."""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ggn_bench.errors import GGNError

MiB = 2**20
STATE_LIMIT_BYTES = 25 * MiB  # a committed last.pt
SHIP_LIMIT_BYTES = 20 * MiB  # a shipped checkpoint
STATE_FILES = ("last.pt", "best.pt", "config.json", "data.json", "log.jsonl")


@dataclass(frozen=True)
class RunPaths:
    """The files of one run: ``state`` holds what resuming needs, ``out`` the rest."""

    out: Path
    state: Path
    committed: bool  # ``state`` is a --state-dir, meant for the repository

    @classmethod
    def of(cls, out: str | Path, state_dir: str | Path | None) -> RunPaths:
        return cls(Path(out), Path(state_dir or out), state_dir is not None)

    @property
    def last(self) -> Path:
        return self.state / "last.pt"

    @property
    def best(self) -> Path:
        return self.state / "best.pt"

    @property
    def log(self) -> Path:
        return self.state / "log.jsonl"

    @property
    def model(self) -> Path:
        return self.out / "model.pt"

    @property
    def summary(self) -> Path:
        return self.out / "log_summary.json"

    @property
    def limit_bytes(self) -> int | None:
        return STATE_LIMIT_BYTES if self.committed else None

    def make(self) -> None:
        self.out.mkdir(parents=True, exist_ok=True)
        self.state.mkdir(parents=True, exist_ok=True)


LIMIT_REASON = (" for training state kept in the repository (--state-dir); train with a smaller --budget or "
                "model, or keep the state out of the repository (--out alone)")


@dataclass(frozen=True)
class Identity:
    """What a resumed checkpoint must share with the run: the method's format, the data, the
    network's config (under ``config_key``) and budget, and the settings."""

    method: str
    data_hash: str
    config_key: str
    header: dict[str, Any]
    hint: str = "--budget"  # the options that set the network, named in a refusal


def refuse_resume(path: Path, doc: dict[str, Any], ours: Identity, changed: list[str]) -> None:
    """Raise the reason a checkpoint cannot continue this run (another data set, network or
    settings); ``changed`` lists the settings that differ."""
    if doc.get("data_hash") != ours.data_hash:
        raise GGNError(f"{path}: trained on data {doc.get('data_hash')}, the data now hashes to {ours.data_hash}; "
                       f"use a new --out to start over")
    theirs = doc.get("train_config", {})
    if changed:
        raise GGNError(f"{path}: was trained with other settings "
                       f"({', '.join(f'{k}={theirs.get(k)!r}' for k in changed)}); "
                       f"resume with the same ones or use a new --out")
    mine, stored = ours.header.get(ours.config_key, {}), doc.get(ours.config_key) or {}
    fields = sorted(k for k in mine if stored.get(k) != mine[k])
    budget = ours.header.get("budget")
    if fields or doc.get("budget") != budget:
        which = f" (budget {doc.get('budget')})" if budget else ""
        differ = f", differing in {', '.join(fields)}" if fields else ""
        raise GGNError(f"{path}: was trained with another {ours.method} config{which}{differ}; resume with the same "
                       f"{ours.hint} or use a new --out")


def finish_state(state_dir: Path, dest: Path, keep: bool = False) -> Path:
    """Export a committed run's ``best.pt`` (else its ``last.pt``), without optimiser state, to
    ``dest`` and remove the state folder (``keep``: leave it)."""
    from ggn_bench.training.checkpoint_io import export_without_training_state, torch_load

    state_dir, dest = Path(state_dir), Path(dest)
    src = next((p for p in (state_dir / "best.pt", state_dir / "last.pt") if p.is_file()), None)
    if src is None:
        raise GGNError(f"{state_dir}: no best.pt or last.pt (not a training state folder, or nothing trained yet)")
    doc = torch_load(src, "training state")
    if not isinstance(doc, dict) or "model" not in doc:
        raise GGNError(f"{src}: not a project checkpoint (no 'model')")
    dest.parent.mkdir(parents=True, exist_ok=True)
    export_without_training_state(doc, dest, SHIP_LIMIT_BYTES)
    if not keep:
        shutil.rmtree(state_dir)
    return dest

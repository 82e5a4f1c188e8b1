"""The training loop every learned method runs (:class:`Trainer`): steps, log windows, periodic
and final checkpoints, the held-out loss and ``best.pt``, ``--max-minutes``, a stop on SIGTERM or
SIGINT that checkpoints first, warm starts, and a resume that takes exactly the steps an
uninterrupted run would.

A method subclasses it and supplies its model, batches, loss and validation through the hooks
(``optimise``, ``validation_loss``, ``training_state`` / ``load_training_state``, and its
checkpoint module's ``header`` and ``read_checkpoint``); everything else, including the RNG state (torch,
numpy, Python) in ``last.pt``, is done here once.
"""

from __future__ import annotations

import contextlib
import json
import signal
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any, ClassVar

import torch

from ggn_bench.data.training_set import TrainingSet, split_objects
from ggn_bench.errors import GGNError
from ggn_bench.training.checkpoint_io import export_without_training_state, write_checkpoint
from ggn_bench.training.config import RunConfig
from ggn_bench.training.data import load_training_set
from ggn_bench.training.device import count_parameters
from ggn_bench.training.log import (
    append_record,
    loss_summary,
    read_log,
    validation_summary,
    window_record,
)
from ggn_bench.training.rng import capture_rng, restore_rng
from ggn_bench.training.state import LIMIT_REASON, Identity, RunPaths, refuse_resume

Progress = Callable[[dict], None] | None
STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT)


@contextlib.contextmanager
def stop_requests() -> Iterator[list[int]]:
    """While inside, SIGTERM and SIGINT do not kill the process: they are recorded (the list the
    context yields), so the loop can end the step it is in, checkpoint and return. A second
    signal stops at once, as without this. A background job (``nohup ... &``) ignores SIGINT
    and a plain SIGTERM would kill it between checkpoints, losing up to ``checkpoint_every``
    steps; with this, ``kill PID`` loses none. Outside the main thread nothing is installed."""
    seen: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield seen
        return

    def note(signum, frame) -> None:
        if seen:
            raise KeyboardInterrupt(f"second {signal.Signals(signum).name}: stopping without a checkpoint")
        seen.append(signum)

    old = {s: signal.signal(s, note) for s in STOP_SIGNALS}
    try:
        yield seen
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


@dataclass
class TrainResult:
    out: Path
    step: int
    stopped_early: bool
    last: dict[str, float] = field(default_factory=dict)  # the last step's record
    epoch: int | None = None  # epoch-based methods: epochs completed

    @property
    def last_loss(self) -> float:
        return next((float(v) for k, v in self.last.items() if k in ("loss", "total")), float("nan"))


class Trainer:
    """The shared skeleton; subclasses set the class attributes and implement the hooks."""

    method: ClassVar[str] = ""  # the name ``ggn-bench train`` gives it
    checkpoints: ClassVar[ModuleType]  # the method's checkpoint module: header(model, **meta), read_checkpoint
    title: ClassVar[str] = ""  # its name in messages
    config_key: ClassVar[str] = "config"  # the checkpoint key of the network's config
    config_options: ClassVar[str] = "--budget"  # the options that set that config
    loss_key: ClassVar[str] = "total"  # the training records' loss
    val_key: ClassVar[str] = "val_total"  # the held-out loss that picks best.pt
    best_without_held_out: ClassVar[bool] = False  # no held-out objects: best.pt is the latest

    def __init__(self, cfg: RunConfig) -> None:
        self.cfg = cfg
        self.paths = RunPaths.of(cfg.out, cfg.state_dir)
        self.step = 0
        self.best_val = float("inf")
        torch.set_num_threads(cfg.threads)

    @property
    def out(self) -> Path:
        return self.paths.out

    @property
    def checkpoint_path(self) -> Path:
        return self.paths.last

    @property
    def total_steps(self) -> int:
        return self.cfg.steps

    @property
    def num_parameters(self) -> int:
        return count_parameters(self.model)

    # ---- hooks --------------------------------------------------------------------------------------
    def optimise(self) -> dict[str, float]:
        """One optimiser step at ``self.step``; its record (losses; ``samples``, ``nan_dropped``)."""
        raise NotImplementedError

    def validation_loss(self) -> dict[str, float]:
        """The held-out loss (``{}`` without held-out objects): the same draws every time."""
        return {}

    def training_state(self) -> dict[str, Any]:
        """Optimisers, schedulers, generators: what ``last.pt`` needs besides weights and RNG."""
        return {}

    def load_training_state(self, state: dict[str, Any]) -> None:
        pass

    def header_meta(self) -> dict[str, Any]:
        """What the method's checkpoint header records besides the network: hands, data, budget."""
        hands = {h: self.hands[h].spec.content_hash() for h in self.train_hands}
        return {"hands": hands, "data_hash": self.data.hash} | (
            {"budget": self.budget} if hasattr(self, "budget") else {})

    def checkpoint_header(self) -> dict[str, Any]:
        """The method's part of every checkpoint: format header, network config, hands, data hash."""
        return self.checkpoints.header(self.model, **self.header_meta())

    def read_checkpoint(self, path: Path) -> dict[str, Any]:
        """A checkpoint of this method, its format checked."""
        return self.checkpoints.read_checkpoint(path)

    def select(self, data: TrainingSet) -> TrainingSet:
        """The part of the data the run trains on (all of it; GenDexGrasp's smoke runs take less)."""
        return data

    def take_data(self, data: TrainingSet | None, hands: dict | None) -> tuple[dict, dict]:
        """Set the run's hands and grasps (given, or read as the settings say) and split them into
        training and held-out objects; some hand must have training grasps."""
        from ggn_bench.hands import load_hand

        cfg = self.cfg
        self.hands = hands or {h: load_hand(h) for h in cfg.hands}
        self.data = self.select(data if data is not None else load_training_set(cfg, self.hands))
        train, val = split_objects(self.data, cfg.val_objects, cfg.seed)
        self.train_hands = [h for h in cfg.hands if train.get(h)]
        if not self.train_hands:
            raise GGNError(f"no usable training grasps for hands {', '.join(cfg.hands)} in {', '.join(cfg.data)}")
        return train, val

    def prepare(self, deadline: float | None, progress: Progress) -> bool:
        """Work before the first step (GenDexGrasp's contact maps); False when ``deadline`` passed."""
        return True

    def validates_now(self) -> bool:
        """Whether this checkpoint measures the held-out loss (not in a pretraining stage)."""
        return True

    def boundary(self) -> bool:
        """A stage or epoch ends at this step: log and checkpoint here whatever the intervals."""
        return False

    def record_extra(self) -> dict[str, Any]:
        """Keys every log record of this step carries (stage, epoch, learning rate)."""
        return {}

    def summarize(self, rows: list[dict]) -> dict[str, Any]:
        return loss_summary(rows, self.loss_key) | validation_summary(rows, self.val_key)

    def after_checkpoint(self) -> None:
        pass

    # ---- state --------------------------------------------------------------------------------------
    def identity(self) -> Identity:
        return Identity(self.title or self.method, self.data.hash, self.config_key, self.checkpoint_header(),
                        self.config_options)

    def save(self, log_summary: dict | None = None) -> dict[str, Any]:
        """Write ``last.pt`` (refused over 25 MiB when it is to be committed); the dict written."""
        state = self.training_state() | {"rng": capture_rng(), "best_val": self.best_val}
        return write_checkpoint(self.paths.last, self.checkpoint_header(), self.model, step=self.step,
                                train_config=self.cfg.to_dict(), log_summary=log_summary, training_state=state,
                                limit_bytes=self.paths.limit_bytes, why=LIMIT_REASON)

    def resume(self) -> bool:
        """Continue from ``last.pt`` when it exists; refuses one of other data, config or settings."""
        path = self.paths.last
        if not path.is_file():
            return False
        doc = self.read_checkpoint(path)
        refuse_resume(path, doc, self.identity(), self.cfg.changed_settings(doc.get("train_config", {})))
        self.model.load_state_dict(doc["model"])  # copies onto the model's device
        state = doc["training_state"]
        self.load_training_state(state)
        restore_rng(state.get("rng", {}))
        self.best_val = float(state.get("best_val", float("inf")))
        self.step = int(doc["step"])
        return True

    def warm_start(self) -> dict[str, Any] | None:
        """``init_from``: another run's weights (more steps, more data, another loss setting), not
        its optimiser; the checkpoint read (None without ``init_from``). The model configs must
        agree but for their ``deviations``, which record the settings, not the network."""
        if not self.cfg.init_from:
            return None
        path = Path(self.cfg.init_from)
        doc = self.read_checkpoint(path)
        if _network(doc.get(self.config_key)) != _network(self.checkpoint_header()[self.config_key]):
            raise GGNError(f"{path}: --init-from needs a checkpoint of the same model config")
        self.model.load_state_dict(doc["model"])
        return doc

    # ---- the loop -----------------------------------------------------------------------------------
    def train_step(self) -> dict[str, float]:
        t0 = time.perf_counter()
        rec = self.optimise()
        self.step += 1
        return rec | {"seconds": time.perf_counter() - t0}

    def run(self, resume: bool = False, progress: Progress = None, until: int | None = None) -> TrainResult:
        """Train to ``total_steps`` (or step ``until``, or ``max_minutes``), saving on the way; a
        run with a state folder continues from it without being asked."""
        cfg = self.cfg
        deadline = None if cfg.max_minutes is None else time.perf_counter() + 60 * cfg.max_minutes
        self.paths.make()
        if resume or self.paths.committed:
            self.resume()
        self.write_run_files()
        if not self.prepare(deadline, progress):
            return self.result({}, stopped=True)
        end = self.total_steps if until is None else min(until, self.total_steps)
        window: list[dict[str, float]] = []
        last: dict[str, float] = {}
        with stop_requests() as stop:
            while self.step < end:
                last = self.train_step()
                window.append(last)
                boundary = self.boundary()
                stopping = bool(stop) or (deadline is not None and time.perf_counter() > deadline)
                if self.step % cfg.log_every == 0 or self.step == end or boundary or (stopping and window):
                    self.log(window_record(self.step, window) | self.record_extra(), progress)
                    window = []
                if self.step % cfg.checkpoint_every == 0 or self.step == end or stopping or boundary:
                    self.checkpoint(progress)
                if stopping and self.step < end:
                    break
        if not self.paths.model.is_file():
            self.checkpoint(progress)
        return self.result(last, stopped=self.step < self.total_steps)

    def result(self, last: dict[str, float], stopped: bool) -> TrainResult:
        return TrainResult(self.out, self.step, stopped, last)

    def write_run_files(self) -> None:
        header = self.checkpoint_header()
        config = {"method": self.method, "train": self.cfg.to_dict(),
                  **{k: header[k] for k in (self.config_key, "budget") if k in header}}
        (self.paths.state / "config.json").write_text(json.dumps(config, indent=2, sort_keys=True))
        data = self.data.summary() | {"hash": self.data.hash}
        (self.paths.state / "data.json").write_text(json.dumps(data, indent=2, sort_keys=True))

    def log(self, rec: dict, progress: Progress) -> None:
        append_record(self.paths.log, rec)
        if progress:
            progress(rec)

    def checkpoint(self, progress: Progress = None) -> None:
        """Validate, save ``last.pt``, export ``model.pt`` and, on a new best, ``best.pt``."""
        new_best = False
        if self.validates_now():
            val = self.validation_loss()
            if val:
                self.log({"step": self.step, **self.record_extra(), **val}, progress)
                new_best = val[self.val_key] < self.best_val
                self.best_val = min(self.best_val, val[self.val_key])
            else:
                new_best = self.best_without_held_out
        summary = self.summarize(read_log(self.paths.log))
        doc = self.save(summary)
        export_without_training_state(doc, self.paths.model)
        if new_best:
            export_without_training_state(doc, self.paths.best)
        self.paths.summary.write_text(json.dumps(summary, indent=2))
        self.after_checkpoint()


def _network(config: Any) -> Any:
    """A model config without its ``deviations`` (what --init-from compares)."""
    return {k: v for k, v in config.items() if k != "deviations"} if isinstance(config, dict) else config

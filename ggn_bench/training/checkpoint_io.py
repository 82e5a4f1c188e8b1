"""Checkpoint files, for every learned method: an atomic ``torch.save`` of a header-tagged dict,
a load that names the file and the problem (another method's file included), the copy without
the optimiser state, and the weight check. What a checkpoint holds stays with each method."""

from __future__ import annotations

import io
import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import torch

from ggn_bench.errors import GGNError
from ggn_bench.fileio import atomic_write, file_sha256

MiB = 2**20


def save_doc(path: Path, doc: dict[str, Any], limit_bytes: int | None = None, why: str = "") -> Path:
    """Write ``doc`` atomically (loadable with ``weights_only=True``); over ``limit_bytes`` nothing
    is written and the error says how large it would have been and ``why`` there is a limit."""
    buf = io.BytesIO()
    torch.save(doc, buf)
    size = buf.getbuffer().nbytes
    if limit_bytes is not None and size > limit_bytes:
        raise GGNError(f"{path}: {size / MiB:.1f} MiB is over the {limit_bytes / MiB:g} MiB limit{why}")
    atomic_write(Path(path), buf.getvalue())
    return Path(path)


def torch_load(path: Path, method: str) -> Any:
    """``torch.load`` on the CPU, weights only; a missing or foreign file is a GGNError naming it."""
    path = Path(path)
    if not path.is_file():
        raise GGNError(f"{path}: {method} checkpoint not found")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises assorted types for foreign or damaged files
        first = str(exc).splitlines()[0] if str(exc) else ""
        raise GGNError(f"{path}: not a readable {method} checkpoint ({type(exc).__name__}: {first})") from None


def read_doc(path: Path, method: str, fmt: str, version: int, what: str = "project checkpoint") -> dict[str, Any]:
    """The raw dict of a checkpoint, its ``format`` header and version checked; another method's
    file is named as such, so a wrong ``--out`` or ``--state-dir`` is plain."""
    return check_header(torch_load(path, method), Path(path), method, fmt, version, what)


def check_header(doc: Any, path: Path, method: str, fmt: str, version: int, what: str = "project checkpoint") -> dict:
    found = doc.get("format") if isinstance(doc, dict) else None
    if found != fmt:
        other = f"; it holds a '{found}' (another method's)" if isinstance(found, str) else ""
        raise GGNError(f"{path}: not a {method} {what} (no '{fmt}' header{other})")
    if doc.get("format_version") != version:
        raise GGNError(f"{path}: checkpoint format version {doc.get('format_version')}, this code reads {version}")
    return doc


def write_checkpoint(path: Path, header: dict[str, Any], model: torch.nn.Module, *, step: int,
                     train_config: dict[str, Any] | None = None, log_summary: dict[str, Any] | None = None,
                     training_state: dict[str, Any] | None = None, limit_bytes: int | None = None,
                     why: str = "") -> dict[str, Any]:
    """A method's ``header`` plus step, settings, log summary and weights, written atomically;
    ``training_state`` (optimisers, RNG) makes it resumable. Returns the dict written."""
    doc = header | {"step": int(step), "train_config": train_config or {}, "log_summary": log_summary or {},
                    "model": model_state(model)}
    if training_state is not None:
        doc["training_state"] = training_state
    save_doc(Path(path), doc, limit_bytes, why)
    return doc


def load_project_or_upstream(path: Path | str, method: str, fmt: str, version: int,
                             project: Callable[[dict, Path, str], Any], upstream: Callable[[Any, Path, str], Any]):
    """``project(doc, path, sha256)`` for a file with the project's ``fmt`` header, else
    ``upstream(doc, path, sha256)``: a method that also reads upstream's released files."""
    path = Path(path).expanduser()
    doc = torch_load(path, method)
    sha = file_sha256(path)
    if isinstance(doc, dict) and doc.get("format") == fmt:
        return project(check_header(doc, path, method, fmt, version), path, sha)
    return upstream(doc, path, sha)


def provenance(doc: dict[str, Any], budget: str) -> dict[str, Any]:
    """Budget, hands, data hash and step of a project checkpoint (what its info records)."""
    return {"budget": str(doc.get("budget", budget)), "hands": dict(doc.get("hands", {})),
            "data_hash": str(doc.get("data_hash", "")), "step": int(doc.get("step", 0))}


# what a project checkpoint may hold beside its header and network config, by type: a file whose
# header matches but whose keys do not is answered naming the key, never with a KeyError later
CONTENT_TYPES: dict[str, Any] = {"model": dict[str, torch.Tensor], "step": int, "hands": dict[str, str],
                                 "data_hash": str, "budget": str, "train_config": dict, "log_summary": dict,
                                 "training_state": dict, "epoch": int}


def check_contents(doc: dict[str, Any], path: Path, method: str, required: tuple[str, ...],
                   kinds: Mapping[str, Any]) -> dict[str, Any]:
    """``doc`` when every ``required`` key is there and every key of ``kinds`` (key -> annotated
    type) it has is of its type; else a GGNError naming the file and the key."""
    for key in required:
        if key not in doc:
            raise GGNError(f"{path}: a {method} checkpoint without '{key}' (damaged, or not written by ggn-bench)")
    for key, hint in kinds.items():
        if key in doc and (problem := type_problem(doc[key], hint)) is not None:
            raise GGNError(problem.message(path, key))
    return doc


def config_from_doc(d: Mapping[str, Any], path: Path, key: str, method: str, config_type: type) -> Any:
    """``config_type.from_dict(d)``, every field present and of its annotated type, else a
    GGNError naming it: a missing field would silently take today's default, and the weights
    then fit another network than the one trained (or fail as "unexpected tensors")."""
    hints = typing.get_type_hints(config_type)
    names = [f.name for f in fields(config_type) if f.init]
    missing = [n for n in names if n not in d]
    if missing:
        more = f" (and {len(missing) - 3} more)" if len(missing) > 3 else ""
        raise GGNError(f"{path}: '{key}' lacks {', '.join(repr(m) for m in missing[:3])}{more}; "
                       "a checkpoint records every field of its config")
    for name in names:
        if (problem := type_problem(d[name], hints.get(name))) is not None:
            raise GGNError(problem.message(path, f"{key}.{name}"))
    try:
        return config_type.from_dict(dict(d))
    except (ValueError, TypeError, KeyError) as exc:
        raise GGNError(f"{path}: incompatible {method} config: {exc}") from None


def model_from_doc(doc: dict[str, Any], path: Path, method: str, key: str, config_type: type,
                   build: Callable[[Any], torch.nn.Module]) -> torch.nn.Module:
    """The network of a project checkpoint: ``build(config_type.from_dict(doc[key]))`` with the
    weights, every config or weight mismatch named."""
    check_contents(doc, path, method, ("model", key), {"model": CONTENT_TYPES["model"], key: dict})
    cfg = config_from_doc(doc[key], path, key, method, config_type)
    try:
        model = build(cfg)
    except (ValueError, TypeError) as exc:  # a field of the right type but a value the network refuses
        raise GGNError(f"{path}: incompatible {method} config: {exc}") from None
    problems = weight_problems(model.state_dict(), doc["model"])
    if problems:
        raise GGNError(f"{path}: weights do not fit its {method} config ({'; '.join(problems)})")
    model.load_state_dict(doc["model"])
    return model


_NOUNS = {bool: "true/false", int: "an integer", float: "a number", str: "a string", type(None): "null",
          dict: "a mapping", torch.Tensor: "a tensor"}


@dataclass(frozen=True)
class TypeProblem:
    """Where inside a value (``""``, ``[2]``, ``[x.weight]``) it is not of its type, what it
    should be there, and what is there instead."""

    where: str
    want: str
    found: Any

    def message(self, path: Path, key: str) -> str:
        return f"{path}: '{key}{self.where}' must be {self.want}, got {shown(self.found)}"


def type_problem(value: Any, hint: Any) -> TypeProblem | None:
    """Where ``value`` is not of the annotated type ``hint`` (None: it is). Plain kinds only:
    scalars, tensors, ``tuple``/``list``, ``dict`` and unions of them; any other annotation
    is not checked."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        problems = [type_problem(value, a) for a in args]
        if None in problems:
            return None
        return TypeProblem("", " or ".join(dict.fromkeys(p.want for p in problems if p)), value)
    if origin in (tuple, list):
        if not isinstance(value, list | tuple):
            return TypeProblem("", "a list", value)
        fixed = origin is tuple and args and args[-1] is not Ellipsis
        if fixed and len(value) != len(args):
            return TypeProblem("", f"a list of {len(args)} values", value)
        item_hints = args if fixed else [args[0] if args else Any] * len(value)
        return _first_item(value, item_hints)
    if origin is dict or hint is dict:
        if not isinstance(value, Mapping):
            return TypeProblem("", "a mapping", value)
        key_hint, value_hint = args if len(args) == 2 else (Any, Any)
        for k, v in value.items():
            if (p := type_problem(k, key_hint)) is not None:
                return TypeProblem(f"[{k!r}]", f"keyed by {p.want}", k)
            if (p := type_problem(v, value_hint)) is not None:
                return TypeProblem(f"[{k}]{p.where}", p.want, p.found)
        return None
    if hint in (bool, str, type(None), torch.Tensor):
        ok = isinstance(value, hint)
    elif hint in (int, float):
        ok = isinstance(value, int | float if hint is float else int) and not isinstance(value, bool)
    else:
        return None
    return None if ok else TypeProblem("", _NOUNS[hint], value)


def _first_item(items: Any, hints: Any) -> TypeProblem | None:
    for i, (item, hint) in enumerate(zip(items, hints, strict=True)):
        if (p := type_problem(item, hint)) is not None:
            return TypeProblem(f"[{i}]{p.where}", p.want, p.found)
    return None


def shown(value: Any) -> str:
    """A value as an error message names it: its type and its first characters."""
    if isinstance(value, torch.Tensor):
        return f"a tensor of shape {tuple(value.shape)}"
    return f"{type(value).__name__} {value!r:.40}"


def is_state_dict(doc: Any) -> bool:
    """A bare ``state_dict()`` (an upstream release format): string keys, tensor values."""
    return isinstance(doc, dict) and bool(doc) and all(
        isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in doc.items())


def without_training_state(doc: dict[str, Any]) -> dict[str, Any]:
    """What ``model.pt``, ``best.pt`` and a shipped checkpoint hold: no optimiser or RNG state."""
    return {k: v for k, v in doc.items() if k != "training_state"}


def export_without_training_state(doc: dict[str, Any], dst: Path, limit_bytes: int | None = None) -> Path:
    """``doc`` (a read ``last.pt``) written to ``dst`` without its optimiser and RNG state."""
    return save_doc(dst, without_training_state(doc), limit_bytes, " for a shipped checkpoint")


def checkpoint_or_shipped(checkpoint: str | Path | None, shipped: Path, missing_message: str) -> Path | str:
    """The checkpoint a generator was given, else the one shipped with the package; an empty
    option with the shipped file missing (an incomplete install) is ``missing_message``."""
    if checkpoint is not None and str(checkpoint).strip():
        return checkpoint
    if not shipped.is_file():
        raise GGNError(missing_message)
    return shipped


def weight_problems(own: Mapping[str, torch.Tensor], theirs: Mapping[str, torch.Tensor],
                    noun: str = "tensors") -> list[str]:
    """Missing and unexpected ``noun`` and shape mismatches (file vs code), five of each named:
    what keeps ``theirs`` from loading strictly where ``own`` is (empty when it fits)."""
    def named(keys: list[str]) -> str:
        return ", ".join(keys[:5]) + (" ..." if len(keys) > 5 else "")

    missing = sorted(set(own) - set(theirs))
    unexpected = sorted(set(theirs) - set(own))
    shapes = [f"{k} {tuple(theirs[k].shape)} vs {tuple(own[k].shape)}" for k in sorted(own)
              if k in theirs and tuple(own[k].shape) != tuple(theirs[k].shape)]
    parts = []
    if missing:
        parts.append(f"missing {noun}: {named(missing)}")
    if unexpected:
        parts.append(f"unexpected {noun}: {named(unexpected)}")
    if shapes:
        parts.append(f"shape mismatches (file vs code): {'; '.join(shapes[:5])}")
    return parts


def model_state(model: torch.nn.Module) -> dict[str, torch.Tensor]:
    """The weights as a checkpoint stores them: detached, on the CPU."""
    return {k: v.detach().cpu() for k, v in model.state_dict().items()}


@dataclass(frozen=True)
class CheckpointInfo:
    """Where a loaded checkpoint came from: the file and its hash, project or upstream, the
    network config and budget, the hands and data it was trained on, and its step."""

    path: Path
    sha256: str
    kind: str  # "project" or "upstream"
    config: Any
    budget: str
    hands: dict[str, str] = field(default_factory=dict)
    data_hash: str = ""
    step: int = 0

    @property
    def short_hash(self) -> str:
        return self.sha256[:12]


INFO_FIELDS = {f.name for f in fields(CheckpointInfo)}


def bare_state_dict(doc: Any) -> Any:
    """``doc`` when it is a bare ``state_dict()`` (an upstream release format), else ``None``."""
    return doc if is_state_dict(doc) else None


@dataclass(frozen=True)
class UpstreamFile:
    """How a method reads upstream's released weights: ``state_of(doc)`` the weights in a file
    (``None``: not one; the error says it should be ``expected``), loaded by ``load`` into
    ``build()``, the ``network`` named when they do not fit."""

    expected: str
    network: str
    state_of: Callable[[Any], Any]
    build: Callable[[], torch.nn.Module]
    load: Callable[[torch.nn.Module, Any], Any]

    def model(self, doc: Any, path: Path, method: str) -> torch.nn.Module:
        """The network (eval mode) of an upstream file; every problem names the file."""
        state = self.state_of(doc)
        if state is None:
            what = type(doc).__name__ if not isinstance(doc, dict) else f"a dict with keys {sorted(map(str, doc))[:5]}"
            raise GGNError(f"{path}: neither a {method} project checkpoint nor {self.expected} (found {what})")
        model = self.build()
        try:
            self.load(model, state)
        except ValueError as exc:
            raise GGNError(f"{path}: does not fit {self.network}: {exc}") from None
        return model.eval()


@dataclass(frozen=True)
class CheckpointFormat:
    """One method's project checkpoint (its ``format`` header, version and the key of its network
    config), so that writing, reading, exporting and loading are written once for all methods."""

    method: str  # the name in messages
    name: str  # the ``format`` header
    version: int
    config_key: str
    fixed: dict[str, Any] = field(default_factory=dict)  # recorded in every header (a cloud's settings)
    what: str = "project checkpoint"
    required: tuple[str, ...] = ()  # keys besides the weights and config that loading reads

    def check(self, doc: dict[str, Any], path: Path) -> dict[str, Any]:
        """``doc`` (its header checked) when its keys are there and of their types (see
        :data:`CONTENT_TYPES`; the fixed ones of the fixed values' types)."""
        kinds = {**CONTENT_TYPES, self.config_key: dict, **{k: type(v) for k, v in self.fixed.items()}}
        return check_contents(doc, Path(path), self.method, ("model", self.config_key, *self.required), kinds)

    def header(self, model: torch.nn.Module, **meta: Any) -> dict[str, Any]:
        """What every checkpoint of the method starts with: format, network config, ``meta``."""
        return {"format": self.name, "format_version": self.version, self.config_key: model.cfg.to_dict(),
                **self.fixed, **meta}

    def read(self, path: Path) -> dict[str, Any]:
        """The raw dict of a checkpoint of this format (header, version and keys checked)."""
        return self.check(read_doc(path, self.method, self.name, self.version, self.what), Path(path))

    def save(self, path: Path, model: torch.nn.Module, *, step: int = 0, **meta: Any) -> Path:
        """A checkpoint of ``model`` without training state (benchmarks, tests)."""
        write_checkpoint(path, self.header(model, **meta), model, step=step)
        return Path(path)

    def export(self, src: Path, dst: Path) -> Path:
        """A copy without the optimiser and RNG state (``model.pt``, ``best.pt``, the shipped file)."""
        return export_without_training_state(self.read(src), Path(dst))

    def model(self, doc: dict[str, Any], path: Path, config_type: type,
              build: Callable[[Any], torch.nn.Module], method: str | None = None) -> torch.nn.Module:
        """The network of a checkpoint dict of this format (``config_type``: its config dataclass,
        with ``from_dict``), every mismatch named."""
        return model_from_doc(doc, path, method or self.method, self.config_key, config_type, build)

    def load(self, path: Path | str, build: Callable[[dict, Path], torch.nn.Module], info: type[CheckpointInfo],
             upstream: UpstreamFile):
        """(network in eval mode, ``info``) of a checkpoint of this format, the network from
        ``build(doc, path)`` and ``info``'s own fields from the same keys of the file; else of an
        upstream file."""
        def project(doc: dict[str, Any], path: Path, sha: str):
            model = build(self.check(doc, path), path).eval()
            own = {f.name: doc[f.name] for f in fields(info) if f.name not in INFO_FIELDS and doc.get(f.name)}
            return model, info(path=path, sha256=sha, kind="project", config=model.cfg,
                               **provenance(doc, model.cfg.name), **own)

        def released(doc: Any, path: Path, sha: str):
            model = upstream.model(doc, path, self.method)
            return model, info(path=path, sha256=sha, kind="upstream", config=model.cfg, budget="upstream")
        return load_project_or_upstream(path, self.method, self.name, self.version, project, released)

"""The package map of docs/architecture.md, enforced: which package may import which.

Every import is read from the source (module level and inside functions alike, since a lazy
import is still a dependency), so a forbidden one fails here before it ships. A subprocess
checks the other half of the report's promise: ``ggn-bench report`` loads no torch, SAPIEN or
trimesh.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "ggn_bench"
BASELINES = PACKAGE.parent / "baselines"

# area -> areas it must never import (an area is a top-level package or module of ggn_bench)
FORBIDDEN: dict[str, set[str]] = {
    "hands": {"objects", "contact", "sim", "generators", "data", "graspgraphnet", "bench", "report", "render"},
    "objects": {"hands", "contact", "sim", "generators", "data", "graspgraphnet", "bench", "report", "render"},
    "contact": {"sim", "generators", "data", "graspgraphnet", "bench", "report", "render"},
    "sim": {"generators", "data", "graspgraphnet", "bench", "report", "render"},
    "generators": {"sim", "data", "graspgraphnet", "bench", "report", "render"},
    "data": {"graspgraphnet", "report", "render"},
    "graspgraphnet": {"sim", "bench", "report", "render"},
    "bench": {"data", "graspgraphnet", "report", "render"},
    "report": {"hands.model", "hands.registry", "objects", "contact", "sim", "generators", "data", "graspgraphnet",
               "bench", "render"},
    "render": {"sim", "generators.registry", "data", "graspgraphnet", "bench"},
    # the training kit: the loop, checkpoint files, the log, the shared options; every learned
    # method uses it, so it knows none of them (nor the runner, the simulator or the report)
    "training": {"contact", "sim", "generators", "data", "graspgraphnet", "bench", "report", "render"},
}
# nothing but the learned methods (and the CLI root) uses the training kit
for _area in ("hands", "objects", "contact", "sim", "generators", "data", "bench", "report", "render"):
    FORBIDDEN[_area].add("training")
# the HTML page (report --format html) is downstream of report and render: only the CLI root imports it
for _upstream in FORBIDDEN.values():
    _upstream.add("page")
FORBIDDEN["page"] = {"sim", "generators.registry", "data", "graspgraphnet", "bench"}
# what data may use of bench: its public executor and provenance, never the run grid itself
DATA_MAY_USE_OF_BENCH = {"bench.grid", "bench.provenance"}
# what training may use of data: the training set (grasps per hand and object), nothing else
TRAINING_MAY_USE_OF_DATA = {"data.training_set"}
MAY_USE = {"data": DATA_MAY_USE_OF_BENCH, "training": TRAINING_MAY_USE_OF_DATA}
THIRD_PARTY_FORBIDDEN = {"report": {"torch", "sapien", "trimesh", "coacd", "yourdfpy"}}


def imports_of(path: Path) -> set[str]:
    """Every module ``path`` imports, absolute and dotted (``ggn_bench.sim.protocol``, ``torch``)."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names |= {f"{node.module}.{a.name}" for a in node.names}  # from ggn_bench import paths
    return names


def area_of(path: Path) -> str:
    rel = path.relative_to(PACKAGE).with_suffix("")
    return rel.parts[0]


def violations() -> list[str]:
    found = baseline_violations()
    for path in sorted(PACKAGE.rglob("*.py")):
        area = area_of(path)
        for name in sorted(imports_of(path)):
            inner = name.removeprefix("ggn_bench.") if name.startswith("ggn_bench.") else None
            if inner is not None:
                allowed = MAY_USE.get(area, set())
                for bad in FORBIDDEN.get(area, ()):
                    if (inner == bad or inner.startswith(bad + ".")) and not any(
                            inner == ok or inner.startswith(ok + ".") for ok in allowed):
                        found.append(f"{path.relative_to(PACKAGE.parent)}: {area} imports {name}")
                if area == "data" and inner.split(".")[0] == "bench" and not any(
                        inner == ok or inner.startswith(ok + ".") for ok in DATA_MAY_USE_OF_BENCH):
                    found.append(f"{path.relative_to(PACKAGE.parent)}: data imports bench internals ({name})")
            else:
                top = name.split(".")[0]
                if top in THIRD_PARTY_FORBIDDEN.get(area, ()):
                    found.append(f"{path.relative_to(PACKAGE.parent)}: {area} imports {name}")
    return found


# baselines are methods like a third party's: the package never imports them, and they use the
# interfaces (hands, objects, contact, generators, data, store), never the runner or the report
BASELINES_MAY_NOT_USE = ("bench", "report", "render", "cli")


def baseline_violations() -> list[str]:
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        found += [f"{path.relative_to(PACKAGE.parent)}: ggn_bench imports {name}"
                  for name in sorted(imports_of(path)) if name.split(".")[0] == "baselines"]
    for path in sorted(BASELINES.rglob("*.py")) if BASELINES.is_dir() else ():
        for name in sorted(imports_of(path)):
            parts = name.split(".")
            if parts[0] == "ggn_bench" and len(parts) > 1 and parts[1] in BASELINES_MAY_NOT_USE:
                found.append(f"{path.relative_to(PACKAGE.parent)}: a baseline imports {name}")
    return found


def test_no_forbidden_import() -> None:
    assert violations() == []


def module_name(path: Path, root: Path) -> str:
    rel = path.relative_to(root.parent).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def import_cycles(root: Path) -> list[list[str]]:
    """The import cycles among the modules below ``root`` (lazy imports count: they still run)."""
    modules = {module_name(p, root): p for p in sorted(root.rglob("*.py"))}
    graph = {m: sorted({n if n in modules else n.rpartition(".")[0] for n in imports_of(p)} & set(modules) - {m})
             for m, p in modules.items()}
    cycles, state = [], dict.fromkeys(graph, 0)  # 0 unseen, 1 on the path, 2 done

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for n in graph[m]:
            if state[n] == 1:
                cycles.append(path[path.index(n):] + [n])
            elif state[n] == 0:
                visit(n, path + [n])
        state[m] = 2

    for m in graph:
        if state[m] == 0:
            visit(m, [m])
    return cycles


def test_no_import_cycle_within_baselines() -> None:
    """A method's cli, train and config modules import one way (cli -> train -> config)."""
    assert import_cycles(BASELINES) == []


def test_the_cycle_check_sees_a_cycle(tmp_path: Path) -> None:
    pkg = tmp_path / "baselines" / "m"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "cli.py").write_text("from baselines.m.train import Trainer\n")
    (pkg / "train.py").write_text("def f():\n    from baselines.m.cli import Config\n")
    assert import_cycles(tmp_path / "baselines") == [["baselines.m.cli", "baselines.m.train", "baselines.m.cli"]]


def test_the_checker_sees_a_lazy_forbidden_import(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The check itself can fail: a function-level ``import torch`` in a report module is found."""
    fake = tmp_path / "ggn_bench"
    (fake / "report").mkdir(parents=True)
    (fake / "sim").mkdir()
    (fake / "report" / "x.py").write_text("def f():\n    import torch\n    from ggn_bench.generators import registry\n")
    (fake / "sim" / "y.py").write_text("from ggn_bench.data.synth import recipe\n")
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", fake)
    monkeypatch.setattr(sys.modules[__name__], "BASELINES", tmp_path / "baselines")
    assert violations() == [
        "ggn_bench/report/x.py: report imports ggn_bench.generators",
        "ggn_bench/report/x.py: report imports ggn_bench.generators.registry",
        "ggn_bench/report/x.py: report imports torch",
        "ggn_bench/sim/y.py: sim imports ggn_bench.data.synth",
        "ggn_bench/sim/y.py: sim imports ggn_bench.data.synth.recipe",
    ]


def test_report_command_loads_no_simulator_or_torch() -> None:
    code = ("import sys; from ggn_bench.cli import build_app; build_app('report'); build_app('check'); "
            "print(sorted(m for m in ('torch', 'sapien', 'trimesh', 'coacd', 'plotly', 'ggn_bench.page') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_no_module_over_600_lines_and_no_function_over_80() -> None:
    """Generated hand-description scripts excepted (``hands/build_descriptions.py`` lives outside the package)."""
    long_modules, long_functions = [], []
    for path in sorted([*PACKAGE.rglob("*.py"), *BASELINES.rglob("*.py")]):
        text = path.read_text()
        if text.count("\n") > 600:
            long_modules.append(f"{path.relative_to(PACKAGE.parent)}: {text.count(chr(10))} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = node.end_lineno - node.lineno + 1
                if n > 80:
                    long_functions.append(f"{path.relative_to(PACKAGE.parent)}:{node.lineno} {node.name}: {n} lines")
    assert long_modules == [] and long_functions == []

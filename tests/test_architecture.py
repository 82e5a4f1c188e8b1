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
}
# the HTML page (report --format html) is downstream of report and render: only the CLI root imports it
for _upstream in FORBIDDEN.values():
    _upstream.add("page")
FORBIDDEN["page"] = {"sim", "generators.registry", "data", "graspgraphnet", "bench"}
# what data may use of bench: its public executor and provenance, never the run grid itself
DATA_MAY_USE_OF_BENCH = {"bench.grid", "bench.provenance"}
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
                for bad in FORBIDDEN.get(area, ()):
                    if inner == bad or inner.startswith(bad + "."):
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

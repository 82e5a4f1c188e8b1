"""The package map of docs/architecture.md, enforced as an allow-list: which area may import which.

The map is the ``imports`` block of docs/architecture.md, read here, so that the doc and the
check cannot drift apart. Every import is read from the source (module level and inside
functions alike, since a lazy import is still a dependency; relative imports resolved); an edge
the map does not allow fails, and so does a module of an area the map does not name. A
subprocess checks the other half of the report's promise: ``ggn-bench report`` loads no torch,
SAPIEN or trimesh.
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "ggn_bench"
BASELINES = PACKAGE.parent / "baselines"
DOC = PACKAGE.parent / "docs" / "architecture.md"
THIRD_PARTY_FORBIDDEN = {"report": {"torch", "sapien", "trimesh", "coacd", "yourdfpy"}}


def import_map(doc: Path | None = None) -> dict[str, set[str]]:
    """area -> what it may import inside ggn_bench (an area, ``area.module`` for that module and
    what is below it, ``*`` for anything), from the doc's fenced ``imports`` block."""
    doc = doc or DOC
    block = re.search(r"```imports\n(.*?)```", doc.read_text(), re.S)
    assert block, f"{doc}: no ```imports block"
    rules: dict[str, set[str]] = {}
    for line in block.group(1).splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            area, _, allowed = line.partition(":")
            rules[area.strip()] = set(allowed.split())
    return rules


def module_name(path: Path, root: Path) -> str:
    rel = path.relative_to(root.parent).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def imports_of_node(node: ast.ImportFrom, path: Path, root: Path | None = None) -> list[str]:
    """The module a ``from ... import`` names, a relative one resolved against ``path``'s package."""
    module = node.module
    if node.level:
        here = module_name(path, root or _root_of(path)).split(".")
        package = here if path.name == "__init__.py" else here[:-1]
        module = ".".join(package[:len(package) - node.level + 1] + ([module] if module else []))
    return [module] if module else []


def imports_of(path: Path, root: Path | None = None) -> set[str]:
    """Every module ``path`` imports, absolute and dotted (``ggn_bench.sim.protocol``, ``torch``);
    a relative import is resolved against the package ``path`` sits in below ``root``."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            for module in imports_of_node(node, path, root):
                names.add(module)
                names |= {f"{module}.{a.name}" for a in node.names}  # from ggn_bench import paths
    return names


def _root_of(path: Path) -> Path:
    """The top package folder ``path`` belongs to (the highest folder with an ``__init__.py``)."""
    root = path.parent
    while (root.parent / "__init__.py").is_file():
        root = root.parent
    return root


def area_of(path: Path) -> str:
    return path.relative_to(PACKAGE).with_suffix("").parts[0]


def allowed(inner: str, rules: set[str]) -> bool:
    return "*" in rules or any(inner == r or inner.startswith(r + ".") for r in rules)


def violations() -> list[str]:
    rules = import_map()
    found = baseline_violations()
    areas = {area_of(p) for p in PACKAGE.rglob("*.py")}
    for path in sorted(PACKAGE.rglob("*.py")):
        area, where = area_of(path), path.relative_to(PACKAGE.parent)
        if area not in rules:
            found.append(f"{where}: area '{area}' is not in the map")
            continue
        for name in sorted(imports_of(path, PACKAGE)):
            if name.startswith("ggn_bench."):  # (the root package itself is every module's parent)
                inner = name.removeprefix("ggn_bench.")
                if inner.split(".")[0] not in areas:  # a name of ggn_bench/__init__.py: __version__
                    inner = "__init__"
                if inner.split(".")[0] != area and not allowed(inner, rules[area]):
                    found.append(f"{where}: {area} imports {name}")
            elif name.split(".")[0] in THIRD_PARTY_FORBIDDEN.get(area, ()):
                found.append(f"{where}: {area} imports {name}")
    return found


def test_every_area_of_the_map_exists() -> None:
    areas = {area_of(p) for p in PACKAGE.rglob("*.py")}
    assert set(import_map()) - areas == set(), "the map names an area that is not in ggn_bench"


# baselines are methods like a third party's: the package never imports them, and of ggn_bench
# they use the method surface only (ggn_bench.api), as graspgraphnet does (its row in the map)
BASELINES_MAY_USE = ("api",)


def baseline_violations() -> list[str]:
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        found += [f"{path.relative_to(PACKAGE.parent)}: ggn_bench imports {name}"
                  for name in sorted(imports_of(path)) if name.split(".")[0] == "baselines"]
    for path in sorted(BASELINES.rglob("*.py")) if BASELINES.is_dir() else ():
        for name in sorted(imports_of(path)):
            parts = name.split(".")
            if parts[0] == "ggn_bench" and (len(parts) == 1 or parts[1] not in BASELINES_MAY_USE):
                found.append(f"{path.relative_to(PACKAGE.parent)}: a baseline imports {name} (use ggn_bench.api)")
    return found


def test_no_forbidden_import() -> None:
    assert violations() == []


def import_cycles(root: Path) -> list[list[str]]:
    """The import cycles among the modules below ``root`` (lazy imports count: they still run).
    ``from pkg import sub`` is an edge to the submodule ``pkg.sub``, not to ``pkg``'s ``__init__``."""
    modules = {module_name(p, root): p for p in sorted(root.rglob("*.py"))}

    def targets(p: Path) -> set[str]:
        out: set[str] = set()
        for node in ast.walk(ast.parse(p.read_text(), str(p))):
            if isinstance(node, ast.Import):
                out |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                module = next(iter(imports_of_node(node, p, root)), None)
                if module:
                    subs = {f"{module}.{a.name}" for a in node.names}
                    out |= (subs & set(modules)) | ({module} if subs - set(modules) else set())
        return {n if n in modules else n.rpartition(".")[0] for n in out} & set(modules)

    graph = {m: sorted(targets(p) - {m}) for m, p in modules.items()}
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


def test_the_checker_sees_edges_the_map_does_not_allow(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The check itself can fail: a lazy import the map does not allow, a relative one, a
    third-party one the report must not load, and an area the map does not name."""
    fake = tmp_path / "ggn_bench"
    for area in ("report", "sim", "extra"):
        (fake / area).mkdir(parents=True)
        (fake / area / "__init__.py").write_text("")
    (fake / "__init__.py").write_text("")
    (fake / "stats.py").write_text("")
    (fake / "report" / "x.py").write_text("from ggn_bench import stats\ndef f():\n    import torch\n"
                                          "    from ggn_bench.generators import registry\n")
    (fake / "sim" / "y.py").write_text("from ..data.synth import recipe\nfrom . import z\n")
    (fake / "extra" / "e.py").write_text("")
    method = tmp_path / "baselines" / "m"
    method.mkdir(parents=True)
    (method / "__init__.py").write_text("")
    (method / "generator.py").write_text("from ggn_bench.api import GraspBatch\n"
                                         "from ggn_bench.hands.model import HandModel\n")
    doc = tmp_path / "architecture.md"
    doc.write_text("```imports\n__init__:\nstats:\nreport: stats  # the utilities\nsim: hands\n```\n")
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", fake)
    monkeypatch.setattr(sys.modules[__name__], "BASELINES", tmp_path / "baselines")
    monkeypatch.setattr(sys.modules[__name__], "DOC", doc)
    assert violations() == [
        "baselines/m/generator.py: a baseline imports ggn_bench.hands.model (use ggn_bench.api)",
        "baselines/m/generator.py: a baseline imports ggn_bench.hands.model.HandModel (use ggn_bench.api)",
        "ggn_bench/extra/__init__.py: area 'extra' is not in the map",
        "ggn_bench/extra/e.py: area 'extra' is not in the map",
        "ggn_bench/report/x.py: report imports ggn_bench.generators",
        "ggn_bench/report/x.py: report imports ggn_bench.generators.registry",
        "ggn_bench/report/x.py: report imports torch",
        "ggn_bench/sim/y.py: sim imports ggn_bench.data.synth",
        "ggn_bench/sim/y.py: sim imports ggn_bench.data.synth.recipe",
    ]


def test_no_import_cycle_within_ggn_bench() -> None:
    assert import_cycles(PACKAGE) == []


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

"""``ggn-bench hands ...``: list, inspect, ablate or generate variants, check and register hands."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from ggn_bench.errors import GGNError
from ggn_bench.hands import registry
from ggn_bench.hands.ablate import ablate_hand
from ggn_bench.hands.model import HandModel
from ggn_bench.hands.names import parse_hand_name, variant_label
from ggn_bench.hands.spec import load_spec
from ggn_bench.hands.urdf import read_urdf_tree
from ggn_bench.hands.variants import derive_variant

app = typer.Typer(no_args_is_help=True, help="Robot hands: list, show, ablate, check, add.")
out = Console(highlight=False)
err = Console(stderr=True, highlight=False)

HandSource = Annotated[
    Path | None,
    typer.Option("--hand-source", help="Build base hands from the reference URDFs in this folder "
                 "(the layout of the multi-hand literature) instead of the shipped descriptions."),
]
AsJson = Annotated[bool, typer.Option("--json", help="Print machine-readable JSON.")]
AllHands = Annotated[bool, typer.Option("--all", help="Also list the variant families (scaled, finger-scaled, "
                                        "distal, locked, two-finger) of each base hand.")]


@app.command("list")
def list_cmd(hand_source: HandSource = None, as_json: AsJson = False, all_hands: AllHands = False) -> None:
    """Every registered hand with its size (with --all, the variant families too)."""
    rows, broken = [], []
    for e in registry.registered_hands(warn=False, families=all_hands):
        error = e.error
        if error is None:
            try:
                hand = registry.load_hand(e.name, hand_source)
            except GGNError as exc:
                if e.kind != "user" and (e.base is None or e.base in registry.base_spec_paths()):
                    raise  # a shipped hand: the installation (or --hand-source) is broken
                error = str(exc)  # one broken user hand must not hide the others
        if error is not None:
            broken.append({"name": e.name, "kind": e.kind, "error": error})
            continue
        rows.append({"kind": e.kind, **({"family": e.family} if e.family else {}), **hand.summary()})
    if as_json:
        print(json.dumps(rows + broken, indent=2))
        return
    t = Table(title="ggn-bench hands")
    t.add_column("name", no_wrap=True)
    t.add_column("kind", no_wrap=True)
    for col in ("links", "joints", "DoF"):
        t.add_column(col, justify="right", no_wrap=True, min_width=len(col))
    t.add_column("fingers")
    t.add_column("source", overflow="fold")
    for r in rows:
        fingers = " ".join(f["id"] for f in r["fingers"])
        if r["kind"] == "ablation":
            source = f"{r['base_hand']} without {' '.join(registry.get_spec(r['name'], hand_source).removed_fingers)}"
        elif r["kind"] == "variant":
            source = f"{r['base_hand']} {variant_label(r['name'], with_base=False)}"
        else:
            source = Path(r["urdf"]).name
        t.add_row(r["name"], r.get("family") or r["kind"], str(r["links"]), str(r["joints"]), str(r["dof"]),
                  fingers, source)
    for r in broken:
        t.add_row(r["name"], f"{r['kind']} (broken)", "-", "-", "-", "-", "[red]cannot be loaded, see below[/]")
    out.print(t)
    for r in broken:
        err.print(f"[bold red]broken hand[/] '{escape(r['name'])}': {escape(r['error'])}", soft_wrap=True)


@app.command("show")
def show_cmd(name: str, hand_source: HandSource = None, as_json: AsJson = False) -> None:
    """Details of one hand: joints with limits, fingers, graph."""
    hand = registry.load_hand(name, hand_source)
    s = hand.summary()
    if as_json:
        print(json.dumps(s, indent=2))
        return
    out.print(f"[bold]{s['name']}[/]  {hand.spec.description}")
    out.print(f"URDF: {s['urdf']}\nsource: {s['source']}\nhash: {s['hash']}")
    out.print(f"links {s['links']}, joints {s['joints']} ({s['movable_joints']} movable, "
              f"{len(s['mimic_joints'])} mimic), actuated DoF {s['dof']}, graph nodes {s['graph_nodes']}, "
              f"palm hub '{s['palm_hub']}'")
    t = Table(title="actuated joints")
    for col in ("#", "joint", "lower", "upper", "open", "finger"):
        t.add_column(col)
    finger_of = {j: f["id"] for f in s["fingers"] for j in f["joints"]}
    for i, (j, qo) in enumerate(zip(s["actuated_joints"], s["open_q"])):
        t.add_row(str(i), j["name"], f"{j['lower']:.3f}", f"{j['upper']:.3f}", f"{qo:.3f}",
                  finger_of.get(j["name"], ""))
    out.print(t)
    for f in s["fingers"]:
        out.print(f"{f['id']} {f['name']}: root joint {f['root_joint']}, tip {f['tip_link']}, "
                  f"joints {', '.join(f['joints'])}")
    out.print(f"abduction joints (left alone by the squeeze): {', '.join(s['abduction_joints']) or '-'}")


@app.command("ablate")
def ablate_cmd(
    hand: str,
    remove: Annotated[list[str], typer.Option("--remove", help="Finger id (F1..) or name; repeatable.")],
    out_dir: Annotated[Path | None, typer.Option("--out", help="Output root (default hands/generated).")] = None,
    hand_source: HandSource = None,
) -> None:
    """Write the URDF and spec of a hand with fingers removed."""
    from ggn_bench import paths

    spec = registry.get_spec(hand, hand_source)
    variant = ablate_hand(spec, remove, out_dir or paths.generated_hands_dir())
    model = HandModel(variant)
    out.print(f"wrote {variant.spec_path.parent}: {variant.name} with {len(model.link_names)} links, "
              f"{model.dof} DoF, fingers {' '.join(f.id for f in variant.fingers)}")


@app.command("generate")
def generate_cmd(
    name: Annotated[str, typer.Argument(help="A variant name: allegro_s1.2, shadow_f2l1.3, allegro_wo_f2d, "
                                        "allegro_lock_f3, allegro_s1.2_wo_f2, ...")],
    out_dir: Annotated[Path | None, typer.Option("--out", help="Output root (default hands/generated).")] = None,
    hand_source: HandSource = None,
) -> None:
    """Write the URDF and spec of a variant (every step of its name) and check them."""
    parsed = parse_hand_name(name)
    if not parsed.is_variant:
        raise GGNError(f"'{name}' is no variant name: write <hand> plus suffixes, e.g. {name}_s1.2 (docs/hands.md)")
    if out_dir is None:
        variant = registry.get_spec(name, hand_source)
    else:
        variant = derive_variant(registry.get_spec(parsed.base, hand_source), parsed, out_dir, name)
    model = HandModel(variant)
    out.print(f"wrote {variant.spec_path.parent}: {variant.name} with {len(model.link_names)} links, "
              f"{model.dof} DoF, fingers {' '.join(f.id for f in variant.fingers)}")


@app.command("check")
def check_cmd(path: Path) -> None:
    """Check a URDF or a spec.yaml: parse, tree, limits, meshes, spec vs URDF, graph."""
    if path.suffix in (".yaml", ".yml"):
        model = HandModel(load_spec(path))
    else:
        read_urdf_tree(path)
        model = HandModel(registry.default_spec(path.stem, path.resolve()))
    s = model.summary()
    out.print(f"[green]ok[/] {path}: {s['links']} links, {s['joints']} joints, {s['dof']} actuated DoF, "
              f"{len(s['mimic_joints'])} mimic, {s['graph_nodes']} graph nodes, {len(s['fingers'])} fingers")


@app.command("add")
def add_cmd(
    name: str,
    urdf: Annotated[Path, typer.Option("--urdf", help="The hand's URDF.")],
    spec: Annotated[Path | None, typer.Option("--spec", help="A spec.yaml with palm frame, fingers, ...")] = None,
    force: Annotated[bool, typer.Option("--force", help="Replace a user hand registered under NAME.")] = False,
) -> None:
    """Register your own hand under NAME (usable everywhere a hand name is)."""
    s = registry.register_user_hand(name, urdf, spec, force=force)
    out.print(f"registered '{s.name}' -> {s.spec_path}")


@app.command("remove")
def remove_cmd(name: str) -> None:
    """Unregister a user hand."""
    registry.unregister_user_hand(name)
    out.print(f"removed '{name}'")

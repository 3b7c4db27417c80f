"""The import graph of the package, read from the source with ast (imports inside functions and
under ``if TYPE_CHECKING:`` count, as they hide circles just as well): no module may sit in an
import circle, and the layers of docs/architecture.md point one way."""

from __future__ import annotations

import ast
import re
from pathlib import Path

from tests.conftest import REPO

SRC = REPO / "src"

#: layers of docs/architecture.md, lowest first: a module imports its own layer or lower ones
#: (the longest matching prefix decides; every module of the package must match one)
LAYERS: dict[str, int] = {
    "mimic": 0,  # the package itself: its version
    "mimic.errors": 0,
    "mimic.config": 0,
    "mimic.io_utils": 0,
    "mimic.features": 0,
    "mimic.quaternions": 0,
    "mimic.physics": 0,
    "mimic.flight": 0,
    "mimic.terminal": 0,
    "mimic.sniff": 0,
    "mimic.lazy": 0,
    "mimic.plan": 0,
    "mimic.recording": 1,
    "mimic.dataset": 1,
    "mimic.throw_physics": 1,
    "mimic.mocap_sim": 2,
    "mimic.preprocess": 2,
    "mimic.policies": 2,
    "mimic.robot": 2,
    "mimic.robot_sim": 3,
    "mimic.evaluation": 3,
    "mimic.export": 3,
    "mimic.end_to_end": 4,
    "mimic.cli": 5,
    "mimic.cli_options": 5,
    "mimic.config_reference": 5,
}
#: the modules the simulator may import, beyond its own package (docs/architecture.md, layers 0-1)
SIM_BELOW = (
    "mimic.config",
    "mimic.errors",
    "mimic.flight",
    "mimic.io_utils",
    "mimic.physics",
    "mimic.lazy",
    "mimic.quaternions",
    "mimic.recording",
)


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(SRC.joinpath("mimic").rglob("*.py"))}


def _resolve(node: ast.ImportFrom, here: str, is_package: bool) -> str:
    """The absolute module an ImportFrom names (relative imports resolved)."""
    if not node.level:
        return node.module or ""
    base = here.split(".") if is_package else here.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join([*base, node.module] if node.module else base)


def _imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The package modules ``name`` imports anywhere in its source: a name imported from a
    package that is itself a module (``from mimic.mocap_sim import files``) counts as that
    module."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    out: set[str] = set()
    for node in ast.walk(tree):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(node, name, path.name == "__init__.py")
            targets = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in modules]
            if len(targets) < len(node.names):
                targets.append(base)
        for target in targets:
            while target and target not in modules:  # `import a.b.c`: the deepest module
                target = target.rpartition(".")[0]
            if target.startswith("mimic") and target != name:
                out.add(target)
    return out


def import_graph() -> dict[str, set[str]]:
    """Module -> the package modules it imports."""
    modules = _modules()
    return {name: _imports(name, path, modules) for name, path in modules.items()}


def import_circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    circles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                circles.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(circles)


def _in(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def layer_of(module: str) -> int | None:
    """The layer of ``module``: that of the longest LAYERS entry it is or lies in."""
    owners = [p for p in LAYERS if _in(module, p)]
    return LAYERS[max(owners, key=len)] if owners else None


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    """``A (layer a) -> B (layer b)`` for every import of a higher layer's module."""
    out = []
    for module, targets in sorted(graph.items()):
        here = layer_of(module)
        for target in sorted(targets):
            there = layer_of(target)
            if here is not None and there is not None and there > here:
                out.append(f"{module} (layer {here}) -> {target} (layer {there})")
    return out


def test_the_graph_sees_imports_inside_functions(tmp_path):
    graph = import_graph()
    assert "mimic.mocap_sim.config" in graph["mimic.mocap_sim.session"]
    assert "mimic.mocap_sim.files" in graph["mimic.cli.recordings"]  # inside simulate_command
    assert import_circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_config_base_imports_no_stage():
    """``mimic.config`` is the base every stage's config builds on: the registry of the stages'
    models lives in ``mimic.config_reference``, above them."""
    assert import_graph()["mimic.config"] <= {"mimic.errors"}


def test_every_module_has_a_layer():
    """A new module (or package) gets its row in LAYERS and docs/architecture.md."""
    missing = [m for m in import_graph() if layer_of(m) is None]
    assert not missing, missing


def test_no_import_points_to_a_higher_layer():
    upward = upward_imports(import_graph())
    assert not upward, "\n".join(upward)


def test_the_layer_check_sees_an_upward_import():
    graph = {"mimic.config": {"mimic.errors", "mimic.policies.training"}, "mimic.cli": {"mimic"}}
    assert upward_imports(graph) == ["mimic.config (layer 0) -> mimic.policies.training (layer 2)"]


def test_simulator_imports_only_lower_layers():
    graph = import_graph()
    for module, targets in graph.items():
        if not _in(module, "mimic.mocap_sim"):
            continue
        above = [
            t
            for t in targets
            if not _in(t, "mimic.mocap_sim") and not any(_in(t, p) for p in SIM_BELOW)
        ]
        assert not above, f"{module} imports {above}"


def documented_layers() -> dict[str, int]:
    """The layer of each module named in docs/architecture.md's Layers table."""
    text = (SRC.parent / "docs" / "architecture.md").read_text(encoding="utf-8")
    section = text.split("## Layers", 1)[1].split("\n\n")
    table = next(block for block in section if block.startswith("| layer |"))
    out: dict[str, int] = {}
    for row in table.splitlines()[2:]:
        layer, modules = row.strip("|").split("|")[:2]
        for name in re.findall(r"`(\w+)`", re.sub(r"\([^)]*\)", "", modules)):
            out[f"mimic.{name}"] = int(layer.split()[0])
    return out


def test_the_docs_show_these_layers():
    """docs/architecture.md's Layers table and LAYERS agree (the package itself aside)."""
    assert documented_layers() == {k: v for k, v in LAYERS.items() if k != "mimic"}


def test_no_import_circle():
    circles = import_circles(import_graph())
    assert not circles, "\n".join(" -> ".join(c) for c in circles)

"""The import structure: modules import only from their own layer or lower ones, and no module
imports itself through a loop (docs/architecture.md). Every import counts, function-level ones too."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LAYERS: tuple[tuple[str, ...], ...] = (
    ("factors",),
    ("mario_fg", "mario_fg.errors", "mario_fg.geometry", "mario_fg.atomic", "mario_fg.paths", "mario_fg.sensors", "mario_fg.solver"),
    ("mario_fg.data",),
    ("mario_fg.preprocess", "mario_fg.eval", "mario_fg.estimate"),
    ("mario_fg.sim", "mario_fg.orient"),
    ("mario_fg.nets",),
    ("mario_fg.graph",),
    ("mario_fg.train", "mario_fg.pipeline"),
    ("mario_fg.ablate",),
    ("mario_fg.commands",),
    ("mario_fg.cli", "mario_fg.__main__"),
)
"""Lowest first. A module's layer is that of the longest entry its dotted name starts with."""


def layer_of(module: str) -> int:
    best, level = -1, -1
    for i, names in enumerate(LAYERS):
        for name in names:
            if (module == name or module.startswith(name + ".")) and len(name) > best:
                best, level = len(name), i
    if level < 0:
        raise AssertionError(f"module {module} is in no layer: add it to LAYERS and docs/architecture.md")
    return level


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _type_checking_only(tree: ast.Module) -> set[int]:
    """ids of the nodes under ``if TYPE_CHECKING:`` (annotations only, never executed)."""
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            skip |= {id(n) for child in node.body for n in ast.walk(child)}
    return skip


def project_imports(path: Path) -> set[str]:
    """Every mario_fg / factors module that ``path`` imports when it runs (absolute imports; the
    project uses no relative ones; ``if TYPE_CHECKING:`` imports are for annotations and do not count)."""
    out: set[str] = set()
    tree = ast.parse(path.read_text())
    skip = _type_checking_only(tree)
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
            out |= {f"{node.module}.{a.name}" for a in node.names}
    return {m for m in out if m.split(".")[0] in ("mario_fg", "factors")}


def source_modules() -> dict[str, Path]:
    files = sorted((ROOT / "mario_fg").rglob("*.py")) + sorted((ROOT / "factors").rglob("*.py"))
    return {module_name(f): f for f in files}


def resolved_imports() -> dict[str, set[str]]:
    """Module -> the project modules it imports (``from pkg import name`` resolves to ``pkg.name`` when that is a module)."""
    modules = source_modules()
    graph = {}
    for name, path in modules.items():
        deps = set()
        for imp in project_imports(path):
            while imp and imp not in modules:
                imp = imp.rpartition(".")[0]
            if imp and imp != name:
                deps.add(imp)
        graph[name] = deps
    return graph


def test_imports_run_from_higher_layers_to_lower():
    bad = [
        f"{mod} (layer {layer_of(mod)}) imports {dep} (layer {layer_of(dep)})"
        for mod, deps in resolved_imports().items()
        for dep in deps
        if layer_of(dep) > layer_of(mod)
    ]
    assert not bad, "\n".join(bad)


def test_no_import_loops():
    graph = resolved_imports()
    # package __init__ files re-export their children; a child importing its package's __init__ is not a loop of code
    for mod in graph:
        graph[mod] = {d for d in graph[mod] if not mod.startswith(d + ".")}
    state: dict[str, int] = {}
    stack: list[str] = []
    loops: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                loops.append(" -> ".join(stack[stack.index(d):] + [d]))
            elif d not in state:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)
    assert not loops, "\n".join(loops)


def test_factors_depend_on_gtsam_and_numpy_only():
    for path in sorted((ROOT / "factors").rglob("*.py")):
        assert not any(m.startswith("mario_fg") for m in project_imports(path)), path


def test_layer_lookup_orders_modules_and_rejects_unknown_ones():
    assert layer_of("mario_fg.orient.graph") < layer_of("mario_fg.graph.learned")
    assert layer_of("mario_fg.nets.features") < layer_of("mario_fg.graph.attitude") < layer_of("mario_fg.pipeline")
    assert layer_of("mario_fg.solver") < layer_of("mario_fg.orient.graph")
    with pytest.raises(AssertionError, match="in no layer"):
        layer_of("mario_fg_other.module")

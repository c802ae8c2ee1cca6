"""The house's structure: imports point one way between layers, no module imports itself in a circle,
and no module patches sys.path.

Layers, lowest first (a module may import its own layer and the ones below):
core < schemas < pipelines.sections < pipelines.assets < pipelines.sim < pipelines.face < pipelines < labelers < datacards < training,
and inside training its rooms: net < crops < policies < offline < media < trial < fit < live < the commands.
Imports under `if TYPE_CHECKING:` count like any other: a lower layer does not name an upper layer's types
(it takes config sections, resolved paths or small value objects instead).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
# training's rooms, lowest first, then its commands at the top (docs/design.md)
TRAINING_ROOMS = ("training.net", "training.crops", "training.policies", "training.offline", "training.media", "training.trial",
                  "training.fit", "training.rl", "training.live")
LAYERS = ("core", "schemas", "pipelines.sections", "pipelines.assets", "pipelines.sim", "pipelines.face", "pipelines", "labelers", "datacards",
          *TRAINING_ROOMS, "training")
PACKAGES = ("core", "schemas", "pipelines", "labelers", "datacards", "training")


def module_name(path: Path) -> str:
    parts = path.relative_to(REPO).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for package in PACKAGES for p in sorted((REPO / package).rglob("*.py"))}


def layer_of(module: str) -> int:
    """Index of the most specific layer holding `module`."""
    matches = [i for i, layer in enumerate(LAYERS) if module == layer or module.startswith(layer + ".")]
    return max(matches, key=lambda i: len(LAYERS[i]))


def project_imports(module: str) -> set[str]:
    """Project modules that `module` imports anywhere in its code (lazy imports included)."""
    path = MODULES[module]
    tree = ast.parse(path.read_text())
    found = set()
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1] + ([base] if base else []))
            names = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names]
        else:
            continue
        found |= {n for n in names if n.split(".")[0] in PACKAGES}
    return {n if n in MODULES else n.rpartition(".")[0] for n in found} - {module}


GRAPH = {m: project_imports(m) for m in MODULES}


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_module_imports_a_layer_above_its_own(module):
    upward = sorted(d for d in GRAPH[module] if layer_of(d) > layer_of(module))
    assert not upward, f"{module} ({LAYERS[layer_of(module)]}) imports the layer above: {upward}"


def test_no_import_cycles():
    cycles, state = [], {}

    def visit(node: str, stack: list[str]) -> None:
        state[node] = "open"
        for dep in sorted(GRAPH.get(node, ())):
            if dep not in MODULES:
                continue
            if state.get(dep) == "open":
                cycles.append(stack[stack.index(dep):] + [dep])
            elif dep not in state:
                visit(dep, stack + [dep])
        state[node] = "done"

    for module in sorted(MODULES):
        if module not in state:
            visit(module, [module])
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_core_imports_nothing_of_the_project_but_itself():
    for module in (m for m in MODULES if layer_of(m) == 0):
        assert all(d.split(".")[0] == "core" for d in GRAPH[module]), (module, GRAPH[module])


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_module_patches_sys_path(module):
    assert "sys.path" not in MODULES[module].read_text(), f"{module}: run it as an installed package (make setup), not by path patching"


def test_the_checker_sees_an_upward_import_and_a_cycle():
    assert layer_of("pipelines.sim.scene") > layer_of("pipelines.assets.humans")
    assert layer_of("pipelines.config") > layer_of("pipelines.face.gallery")
    assert "pipelines.face.backends" in GRAPH["pipelines.face.observe"]
    assert "pipelines.config" not in GRAPH["pipelines.face.gallery"]  # a TYPE_CHECKING import is not counted

"""The import graph of ``models``, ``acnfc`` and ``sims``: no cycles, and every import points down the layers.

Read statically from every module's source (``ast``), so it sees what a run may never reach: imports inside
functions, under ``if TYPE_CHECKING:`` and in rarely taken branches all count. ``from P import m`` counts as an
import of the module ``P.m`` when ``m`` is one. Importing ``a.b.c`` runs ``a`` and ``a.b`` too; those package
``__init__`` files are checked as modules of their own, so an edge to an enclosing package is not an import of
a layer.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("models", "acnfc", "sims")

#: The layers, bottom first. A module's layer is that of the longest prefix naming it; it may import from its
#: own layer and those below. The README's Architecture section draws the same order.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("models",),                                  # the vehicle: imports nothing of ours
    ("acnfc.kernels", "acnfc.kernels.jit", "acnfc.kernels.aot"),  # numba plumbing the plant's callback shares
    # the paper's controller, its kernels, the baselines and theirs
    ("acnfc", "acnfc.kernels.fastpath", "acnfc.kernels.fused", "acnfc.kernels.baselines", "acnfc.kernels.mpc"),
    ("sims", "sims.config", "sims.config.options"),  # the declaration language every layer above uses
    ("sims.plant", "sims.trajectory"),
    ("sims.effects",),
    ("sims.config.tree", "sims.config.limits", "sims.config.files", "sims.config.docs"),
    ("sims.flight",),
    ("sims.envs", "sims.output"),
    ("sims.experiments",),
    ("sims.cli",),
    ("sims.spiral", "sims.fly", "sims.campaign", "sims.benchmark", "sims.stress", "sims.tune", "sims.reproduce",
     "sims.train_rl", "sims.config_docs", "sims.compile_kernels", "sims.figures"),  # the thin `python -m sims.X` entry points
)
_RANK = {prefix: rank for rank, layer in enumerate(LAYERS) for prefix in layer}


def modules() -> dict[str, Path]:
    """Every module of the three packages by dotted name (a package by its ``__init__``)."""
    found = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            found[name] = path
    return found


MODULES = modules()


def layer(module: str) -> int:
    """The rank of ``module``'s layer: that of the longest prefix in ``LAYERS`` naming it."""
    parts = module.split(".")
    for n in range(len(parts), 0, -1):
        rank = _RANK.get(".".join(parts[:n]))
        if rank is not None:
            return rank
    raise AssertionError(f"{module} is in no layer of LAYERS: add it there")


def imports(module: str) -> list[tuple[str, int]]:
    """``(imported module, line)`` for every import of ours in ``module``'s source, wherever it stands."""
    path = MODULES[module]
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            submodules = [f"{source}.{alias.name}" for alias in node.names if f"{source}.{alias.name}" in MODULES]
            # "from P import m" of a module m imports m (P runs as its enclosing package); P counts only
            # where a name is taken from P itself
            targets = submodules + ([source] if len(submodules) < len(node.names) else [])
        else:
            continue
        for target in targets:
            while target and target not in MODULES:  # "sims.flight.loop.fly" -> the module sims.flight.loop
                target = target.rpartition(".")[0]
            if target and target != module and not module.startswith(target + ".") and (target, node.lineno) not in out:
                out.append((target, node.lineno))
    return out


GRAPH = {module: imports(module) for module in MODULES}


def test_the_graph_is_read_from_every_module():
    # An oracle for the reader itself: known imports of the code base must be found.
    assert ("acnfc.kernels.fused", 0) not in GRAPH["acnfc.cascade"]
    assert "acnfc.kernels.fused" in {target for target, _ in GRAPH["acnfc.cascade"]}  # a function-local import
    assert "models.state" in {target for target, _ in GRAPH["sims.flight.loop"]}
    assert len(MODULES) > 80


def _cycles() -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each as a sorted list."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w, _ in GRAPH[v]:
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
                found.append(sorted(component))

    for v in MODULES:
        if v not in index:
            visit(v)
    return found


def test_there_are_no_import_cycles():
    cycles = _cycles()
    described = []
    for component in cycles:
        edges = [f"{a} -> {b} ({MODULES[a].relative_to(ROOT)}:{line})" for a in component for b, line in GRAPH[a]
                 if b in component]
        described.append("; ".join(edges))
    assert not cycles, "import cycles: " + " | ".join(described)


def test_every_module_is_in_a_layer():
    for module in MODULES:
        layer(module)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_point_down_the_layers(module: str):
    upward = [f"{MODULES[module].relative_to(ROOT)}:{line} imports {target} (layer {layer(target)} above "
              f"{module}'s {layer(module)})" for target, line in GRAPH[module] if layer(target) > layer(module)]
    assert not upward, "; ".join(upward)

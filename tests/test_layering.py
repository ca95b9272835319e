"""The package's import graph: no cycle, and every import goes down the layers.

Every import statement of every module is read from the source (function-local ones too), resolved
to the nfexp module it names, and checked: the graph has no cycle; each layer imports only layers
below it; the config schema and the layout import no kernel (no numba).
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "nfexp"

#: the layers, bottom first; a module may import its own layer's modules and those of lower layers
LAYERS = [
    {"nfexp.version", "nfexp.layout", "nfexp.wiring", "nfexp.metricdefs", "nfexp.jit", "nfexp.text"},
    {"nfexp.config", "nfexp.models"},
    {"nfexp.prepare"},
    {"nfexp.sim"},
    {"nfexp.runs"},
    {"nfexp.fmu", "nfexp.review", "nfexp.studies", "nfexp.docs"},
    {"nfexp.cli", "nfexp"},
]


def module_name(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imports_of(path: Path) -> set[str]:
    """The nfexp modules a source file imports, anywhere in it (relative imports resolved)."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "nfexp"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] != "nfexp":
                continue
            for a in node.names:           # "from . import x" may name a submodule
                sub = f"{mod}.{a.name}"
                out.add(sub if (PKG.parent / Path(*sub.split("."))).with_suffix(".py").exists()
                        or (PKG.parent / Path(*sub.split(".")) / "__init__.py").exists() else mod)
    # the package root's lazy attributes (importlib by name)
    if name == "nfexp":
        src = path.read_text()
        out |= {m for m in ("nfexp.config", "nfexp.prepare", "nfexp.sim", "nfexp.runs") if f'"{m}"' in src}
    return out - {name}


def graph() -> dict[str, set[str]]:
    return {module_name(p): imports_of(p) for p in PKG.rglob("*.py")}


def layer_of(mod: str) -> int:
    """The layer of the longest LAYERS entry that is ``mod`` or a package containing it."""
    best = None
    for i, layer in enumerate(LAYERS):
        for top in layer:
            if (mod == top or mod.startswith(top + ".")) and (best is None or len(top) > len(best[1])):
                best = (i, top)
    assert best is not None, f"{mod} is in no layer: add it to LAYERS"
    return best[0]


def third_party_imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            out.add(node.module.split(".")[0])
    return out - {"nfexp"}


def test_every_module_has_a_layer():
    for mod in graph():
        layer_of(mod)


def test_no_import_cycle():
    g = graph()
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for n in sorted(g.get(m, ())):
            if state.get(n) == 1:
                raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(n):] + [n]))
            if n in g and state.get(n) is None:
                visit(n)
        stack.pop()
        state[m] = 2

    for m in sorted(g):
        if state.get(m) is None:
            visit(m)


def test_imports_go_down_the_layers():
    bad = []
    for mod, deps in graph().items():
        for d in deps:
            if layer_of(d) > layer_of(mod):
                bad.append(f"{mod} (layer {layer_of(mod)}) imports {d} (layer {layer_of(d)})")
    assert not bad, bad


#: what the config may import besides itself: the layout, the text escape, and the one model module
#: of plain Python (the lumped parameters, eq. 2.5) that the schema validates with
CONFIG_MAY_IMPORT = {"nfexp.layout", "nfexp.text", "nfexp.models.lumped"}


def _source(mod: str) -> Path:
    src = (PKG.parent / Path(*mod.split("."))).with_suffix(".py")
    return src if src.exists() else PKG.parent / Path(*mod.split(".")) / "__init__.py"


def _closure(g: dict, top: str) -> set[str]:
    """Every module importing ``top`` (or one of its modules) runs: the imports followed to the end,
    with the packages they are in (a package's __init__ runs before its module)."""
    seen, todo = set(), [m for m in g if m == top or m.startswith(top + ".")]
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        parts = m.split(".")
        todo += [".".join(parts[:i]) for i in range(2, len(parts))]
        todo += sorted(g.get(m, ()))
    return seen


@pytest.mark.parametrize("top", ["nfexp.layout", "nfexp.metricdefs", "nfexp.config"])
def test_declarations_and_schema_import_no_kernel(top):
    """The layout and the metrics' declaration import nothing of nfexp; the config imports only the
    layout, the text escape and the lumped parameters (and itself), and nothing it imports, to the
    end, imports numba."""
    g = graph()
    for mod, deps in g.items():
        if mod == top or mod.startswith(top + "."):
            allowed = (CONFIG_MAY_IMPORT | {m for m in g if m.startswith("nfexp.config")}
                       if top == "nfexp.config" else set())
            assert deps <= allowed, (mod, deps - allowed)
    for mod in _closure(g, top):
        assert not third_party_imports(_source(mod)) & {"numba", "llvmlite", "scipy", "pandas"}, mod
        assert mod != "nfexp.jit", f"{top} imports the compile switch"


def test_the_graph_is_read_for_real():
    """The walk sees function-local and relative imports (so the checks above can fail)."""
    g = graph()
    assert "nfexp.models.controller" in g["nfexp.sim.loops"]
    assert {"nfexp.runs.frontdoor", "nfexp.runs.folder"} <= g["nfexp.cli"]   # imported inside commands
    assert "nfexp.layout" in g["nfexp.models.fuzzy"]
    assert layer_of("nfexp.models.plant") == 1 and layer_of("nfexp") == len(LAYERS) - 1
    assert "numba" in third_party_imports(PKG / "jit.py")
    # the closure follows imports to the end and runs the packages' __init__ (so the kernel check can fail)
    assert {"nfexp.models", "nfexp.models.lumped"} <= _closure(g, "nfexp.config")
    assert "nfexp.jit" in _closure(g, "nfexp.prepare") and "nfexp.jit" not in _closure(g, "nfexp.config")

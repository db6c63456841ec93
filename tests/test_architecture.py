"""The package's shape, measured: no import cycles (imports inside functions count), imports
flow one way through the layers, no module over 600 lines, no docstring citing a file that is
not in the repository."""
from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "localshade"

#: lower layers first; a module may import its own layer and the layers before it
LAYERS = [
    {"localshade._version", "localshade.errors", "localshade.runtime", "localshade.limits"},
    {"localshade.io"},
    {"localshade.scene"},
    {"localshade.local"},
    {"localshade.reference"},
    {"localshade.plugins"},
    {"localshade.measure"},
    {"localshade.ci", "localshade.study", "localshade.fit"},
    {"localshade.report"},
    # the package root is the public façade (``localshade.init``): nothing inside imports it
    {"localshade.cli", "localshade.__main__", "localshade"},
]


def _modules() -> dict[str, Path]:
    out = {}
    for path in PKG.rglob("*.py"):
        rel = path.relative_to(ROOT).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _resolve(name: str) -> str | None:
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _imports(mod: str, path: Path) -> set[str]:
    """Every localshade module ``mod`` imports, at any depth of its code."""
    tree = ast.parse(path.read_text(), str(path))
    is_pkg = path.name == "__init__.py"
    base = mod.split(".") if is_pkg else mod.split(".")[:-1]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                stem = ".".join(base[: len(base) - node.level + 1] + ([node.module] if node.module else []))
            else:
                stem = node.module or ""
            names = [f"{stem}.{a.name}" if f"{stem}.{a.name}" in MODULES else stem for a in node.names]
        else:
            continue
        for n in names:
            if n.startswith("localshade"):
                r = _resolve(n)
                # "from localshade.x import y": y may be a name in x, not a module
                if r and r != mod:
                    found.add(r)
    return found


GRAPH = {m: _imports(m, p) for m, p in MODULES.items()}


def _layer(mod: str) -> int:
    for i, layer in enumerate(LAYERS):
        for prefix in layer:
            if mod == prefix or (prefix != "localshade" and mod.startswith(prefix + ".")):
                return i
    raise AssertionError(f"module {mod} is in no layer of tests/test_architecture.py")


def _edges_up():
    for mod, deps in GRAPH.items():
        for dep in deps:
            if _layer(dep) > _layer(mod):
                yield mod, dep


def test_every_module_has_a_layer():
    for mod in MODULES:
        _layer(mod)


def test_imports_flow_one_way():
    up = sorted(_edges_up())
    assert not up, "imports against the layer order:\n" + "\n".join(f"{a} -> {b}" for a, b in up)


def test_no_import_cycles():
    index, low, stack, on, sccs = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in GRAPH[v]:
            if w not in GRAPH:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                sccs.append(sorted(comp))

    for v in GRAPH:
        if v not in index:
            visit(v)
    assert not sccs, "import cycles:\n" + "\n".join(" ⇄ ".join(c) for c in sccs)


def test_few_modules_at_the_top():
    top = [p for p in PKG.glob("*.py")]
    assert len(top) <= 12, sorted(p.name for p in top)


@pytest.mark.parametrize("path", sorted(PKG.rglob("*.py")), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_module_over_600_lines(path):
    n = len(path.read_text().splitlines())
    assert n <= 600, f"{path.relative_to(ROOT)} has {n} lines"


def test_no_citation_of_missing_files():
    bad = []
    for path in list(PKG.rglob("*.py")) + list((ROOT / "benchmarks").glob("*.py")) + list((ROOT / "docs").glob("*.md")):
        text = path.read_text()
        if re.search(r"DESIGN\s*§", text):
            bad.append(f"{path.relative_to(ROOT)}: cites DESIGN §")
        for ref in re.findall(r"docs/[\w.-]+\.md", text):
            if not (ROOT / ref).exists():
                bad.append(f"{path.relative_to(ROOT)}: cites {ref}, which does not exist")
    assert not bad, "\n".join(bad)

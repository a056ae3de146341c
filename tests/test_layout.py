"""The house's layout, checked from the sources: sizes, layers, private names, import cycles.

- no module of ``formctl``, ``solvers`` or ``sims`` is over :data:`MAX_LINES` lines;
- ``sims/`` holds at most :data:`MAX_SIMS_TOP` top-level modules (it is grouped by block);
- imports point one way, ``sims -> formctl -> solvers``;
- no module reads another module's private name (``from m import _x``, or ``m._x`` on
  an imported module), anywhere in ``formctl``, ``solvers``, ``sims``, ``benchmarks``;
- the import graph of our modules has no cycle, counting the imports made inside
  functions (a lazy import must not be the way round a cycle).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("formctl", "solvers", "sims")
CHECKED = (*PACKAGES, "benchmarks")
#: The longest module the house keeps (issue 22).
MAX_LINES = 700
#: Top-level modules of sims/ (``__init__.py`` counted); the rest are packages by block.
MAX_SIMS_TOP = 6
#: Which packages each package may import (the layers).
LAYERS = {"solvers": set(), "formctl": {"solvers"}, "sims": {"formctl", "solvers"}}


def _modules(top: str) -> dict[str, Path]:
    """Dotted module name -> file, for every ``.py`` under ``top``."""
    out = {}
    for path in sorted((ROOT / top).rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = {name: path for top in CHECKED for name, path in _modules(top).items()}


def _is_package(name: str) -> bool:
    return MODULES[name].name == "__init__.py"


def _resolve(module: str, node: ast.ImportFrom) -> str:
    """The absolute name a ``from ... import`` refers to."""
    if not node.level:
        return node.module or ""
    base = module.split(".") if _is_package(module) else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join([*base, *([node.module] if node.module else [])])


def _type_checking(node: ast.AST) -> bool:
    return isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)


def _imports(module: str) -> list[tuple[str, list[str], int]]:
    """``(imported module, names, line)`` of every import of ``module``, functions
    included, ``if TYPE_CHECKING:`` blocks not (they never run)."""
    tree = ast.parse(MODULES[module].read_text(encoding="utf-8"))
    out: list[tuple[str, list[str], int]] = []

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if _type_checking(child):
                continue
            if isinstance(child, ast.Import):
                out.extend((a.name, [], child.lineno) for a in child.names)
            elif isinstance(child, ast.ImportFrom):
                out.append((_resolve(module, child), [a.name for a in child.names], child.lineno))
            visit(child)

    visit(tree)
    return out


def _edges(module: str) -> set[str]:
    """Our modules that ``module`` imports: ``from p import m`` of a module is ``p.m``."""
    out = set()
    for target, names, _ in _imports(module):
        hits = [f"{target}.{n}" for n in names if f"{target}.{n}" in MODULES]
        if hits:
            out.update(hits)
        if target in MODULES and len(hits) < len(names or [None]):
            out.add(target)
    out.discard(module)
    return out


@pytest.mark.parametrize("top", PACKAGES)
def test_no_module_is_over_the_house_length(top):
    long = {
        name: n
        for name, path in _modules(top).items()
        if (n := len(path.read_text(encoding="utf-8").splitlines())) > MAX_LINES
    }
    assert not long, f"modules over {MAX_LINES} lines: {long}"


def test_sims_is_grouped_by_block():
    top = sorted(p.name for p in (ROOT / "sims").glob("*.py"))
    assert len(top) <= MAX_SIMS_TOP, f"sims/ has {len(top)} top-level modules: {top}"


@pytest.mark.parametrize("top", PACKAGES)
def test_imports_point_one_way(top):
    # A package's __main__ is the program ``python -m <package>`` (formctl's runs the
    # CLI of sims), not a module of the library: nothing imports it.
    wrong = [
        f"{name}:{line} imports {target}"
        for name in _modules(top)
        if not name.endswith(".__main__")
        for target, _, line in _imports(name)
        if target.split(".")[0] in set(PACKAGES) - {top} - LAYERS[top]
    ]
    assert not wrong, "imports against the layers sims -> formctl -> solvers:\n" + "\n".join(wrong)


def test_no_module_reads_another_modules_private_names():
    found = []
    for name, path in MODULES.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        modules_bound = set()
        for target, names, line in _imports(name):
            for n in names:
                if n.startswith("_") and not n.startswith("__"):
                    found.append(f"{name}:{line} imports {n} from {target}")
                if f"{target}.{n}" in MODULES:
                    modules_bound.add(n)
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                modules_bound.update(a.asname or a.name.split(".")[0] for a in node.names)
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Attribute)
                and node.attr.startswith("_")
                and not node.attr.startswith("__")
                and isinstance(node.value, ast.Name)
                and node.value.id in modules_bound
            ):
                found.append(f"{name}:{node.lineno} reads {node.value.id}.{node.attr}")
    assert not found, "private names read across modules:\n" + "\n".join(found)


def test_the_import_graph_has_no_cycle():
    graph = {name: _edges(name) for name in MODULES}
    state: dict[str, int] = {}  # 1 on the path, 2 done
    cycles = []

    def walk(node: str, path: list[str]) -> None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycles.append(" -> ".join([*path[path.index(nxt) :], nxt]))
            elif nxt not in state:
                walk(nxt, path)
        path.pop()
        state[node] = 2

    for name in sorted(graph):
        if name not in state:
            walk(name, [])
    assert not cycles, "import cycles (functions' imports counted):\n" + "\n".join(cycles)


def test_the_checks_see_what_they_look_for(tmp_path, monkeypatch):
    """The scans find a private import, a private attribute of a module and a cycle
    when there is one (on a throw-away tree), so a passing run means something."""
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "__init__.py").write_text("")
    (tmp_path / "pkg" / "a.py").write_text("from .b import _hidden\n")
    (tmp_path / "pkg" / "b.py").write_text(
        "def f():\n    from . import a\n    return a._x\n_hidden = 1\n"
    )
    monkeypatch.setattr(__import__(__name__), "ROOT", tmp_path)
    monkeypatch.setattr(__import__(__name__), "MODULES", _modules("pkg"))
    with pytest.raises(AssertionError, match=r"pkg.a:1 imports _hidden from pkg.b"):
        test_no_module_reads_another_modules_private_names()
    with pytest.raises(AssertionError, match=r"reads a._x"):
        test_no_module_reads_another_modules_private_names()
    with pytest.raises(AssertionError, match=r"pkg.a -> pkg.b -> pkg.a"):
        test_the_import_graph_has_no_cycle()

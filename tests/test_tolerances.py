"""The tolerance table is well-formed, and it stays the only one.

``tests/tolerances.py`` holds every tolerance of the suite, each with its
reason.  These tests check the table itself (values, reasons) and scan the
test modules (their source, with :mod:`ast`) for what would start a second
table: a module-level tolerance constant, or ``TOL`` taken from anywhere but
``tolerances`` (a conftest in particular).
"""

from __future__ import annotations

import ast
import io
import math
import re
import tokenize
from pathlib import Path

import pytest
from tolerances import TOL

TESTS = Path(__file__).resolve().parent
TABLE = TESTS / "tolerances.py"

#: Modules the scan leaves out, each with the reason.
EXEMPT = {
    # This module: the thresholds below are the scan's own, not tolerances.
    Path(__file__).name,
}

#: Names that say "tolerance": TOL, TOLS, *_TOL, ATOL, RTOL, TOLERANCE(S), ...
SUSPECT_NAME = re.compile(r"(?:^|_)(?:TOL|TOLS|ATOL|RTOL|TOLERANCES?)(?:_|$)", re.IGNORECASE)
#: A bare positive number this small at module level is a tolerance in all but name.
SUSPECT_SIZE = 1e-3
_OPERATORS = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
    ast.Pow: lambda a, b: a**b,
}


def _positive(value: object) -> bool:
    return (
        isinstance(value, (int, float))
        and not isinstance(value, bool)
        and math.isfinite(value)
        and value > 0
    )


# --------------------------------------------------------------------------- the table
@pytest.mark.parametrize("name", sorted(TOL))
def test_every_entry_is_a_positive_value_or_a_band(name):
    value = TOL[name]
    assert re.fullmatch(r"[a-z][a-z0-9_]*", name), f"{name!r}: not a snake_case name"
    if isinstance(value, tuple):
        assert len(value) == 2, f"{name}: a band is (low, high), got {value!r}"
        low, high = value
        assert _positive(low), f"{name}: low {low!r} is not a positive number"
        assert _positive(high), f"{name}: high {high!r} is not a positive number"
        assert low < high, f"{name}: band {value!r} is empty"
    elif isinstance(value, dict):  # one value per case, e.g. per vehicle
        assert value, f"{name}: no cases"
        for case, v in value.items():
            assert isinstance(case, str), f"{name}: case {case!r} is not a name"
            assert _positive(v), f"{name}[{case!r}] = {v!r} is not a positive number"
    else:
        assert _positive(value), f"{name} = {value!r} is not a positive number"


def _table_node(source: str) -> ast.Dict:
    for node in ast.parse(source).body:
        target = node.target if isinstance(node, ast.AnnAssign) else None
        if isinstance(node, ast.Assign) and len(node.targets) == 1:
            target = node.targets[0]
        if isinstance(target, ast.Name) and target.id == "TOL":
            assert isinstance(node.value, ast.Dict), "TOL is not a dict display"
            return node.value
    raise AssertionError("tolerances.py assigns no TOL")


def test_every_entry_keeps_its_reason():
    # Each key is written under a comment of its own: the comment block ends on
    # the line above the key, and no other entry sits in between.
    source = TABLE.read_text(encoding="utf-8")
    comments = {
        tok.start[0]
        for tok in tokenize.generate_tokens(io.StringIO(source).readline)
        if tok.type == tokenize.COMMENT and tok.line.strip().startswith("#")
    }
    table = _table_node(source)
    keys = [k for k in table.keys if isinstance(k, ast.Constant)]
    assert len(keys) == len(table.keys) == len(TOL), "every key is a literal string, once"
    previous_end = table.lineno
    for key, value in zip(table.keys, table.values, strict=True):
        assert isinstance(key, ast.Constant)
        above = key.lineno - 1
        assert above in comments, f"{key.value!r} has no reason above it"
        assert above > previous_end, f"{key.value!r} shares its comment with the entry above"
        previous_end = value.end_lineno or value.lineno


# --------------------------------------------------------------------------- the scan
def _number(node: ast.AST) -> float | None:
    """The value of arithmetic on number literals (``2e-4``, ``0.5e-4 + 1e-9``), else None."""
    if isinstance(node, ast.Constant):
        return node.value if _positive(node.value) or node.value == 0 else None
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        value = _number(node.operand)
        return None if value is None else (-value if isinstance(node.op, ast.USub) else value)
    if isinstance(node, ast.BinOp) and type(node.op) in _OPERATORS:
        left, right = _number(node.left), _number(node.right)
        if left is None or right is None:
            return None
        try:
            return _OPERATORS[type(node.op)](left, right)
        except (ArithmeticError, ValueError):
            return None
    return None


def _small_literals(node: ast.AST) -> list[float]:
    """Positive numbers <= SUSPECT_SIZE written in ``node`` as literals or their displays."""
    value = _number(node)
    if value is not None:
        return [value] if _positive(value) and value <= SUSPECT_SIZE else []
    if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
        return [v for e in node.elts for v in _small_literals(e)]
    if isinstance(node, ast.Dict):
        return [v for e in node.values for v in _small_literals(e)]
    return []


def _reads_the_table(node: ast.AST) -> bool:
    return any(isinstance(n, ast.Name) and n.id == "TOL" for n in ast.walk(node))


def violations(source: str) -> list[str]:
    """What in a test module's ``source`` starts a tolerance table of its own."""
    tree = ast.parse(source)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module in ("conftest", "tests.conftest"):
            found.append(f"line {node.lineno}: imports from {node.module}")
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name in ("conftest", "tests.conftest"):
                    found.append(f"line {node.lineno}: imports {alias.name}")
        if (
            isinstance(node, ast.ImportFrom)
            and node.module != "tolerances"
            and any(alias.name == "TOL" for alias in node.names)
        ):
            found.append(f"line {node.lineno}: TOL from {node.module}, not tolerances")
    for node in tree.body:
        if isinstance(node, ast.Assign):
            targets, value = node.targets, node.value
        elif isinstance(node, ast.AnnAssign) and node.value is not None:
            targets, value = [node.target], node.value
        else:
            continue
        names = [n.id for t in targets for n in ast.walk(t) if isinstance(n, ast.Name)]
        if _reads_the_table(value):
            continue  # an alias of an entry (GEOM = TOL["geometry_abs"]) is the table
        for name in names:
            if SUSPECT_NAME.search(name):
                found.append(f"line {node.lineno}: module-level tolerance {name}")
            elif small := _small_literals(value):
                found.append(f"line {node.lineno}: {name} = {small[0]!r}, a tolerance by its size")
    return found


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("TOL = 1e-9", "module-level tolerance TOL"),
        ("TOL = {'a': 1.0}", "module-level tolerance TOL"),
        ("ANGLE_ATOL = 0.5", "module-level tolerance ANGLE_ATOL"),
        ("RK4 = 1e-10", "RK4 = 1e-10, a tolerance by its size"),
        ("LIMITS = {'x': 1.0, 'y': 2e-4}", "LIMITS = 0.0002, a tolerance by its size"),
        ("EPS = 0.5e-4 + 0.5e-4", "EPS = 0.0001, a tolerance by its size"),
        ("STEP = 2 * 1e-9", "STEP = 2e-09, a tolerance by its size"),
        ("from conftest import TOL", "imports from conftest"),
        ("from tests.conftest import TOL", "imports from tests.conftest"),
        ("import conftest", "imports conftest"),
        ("from qp_helpers import TOL", "TOL from qp_helpers, not tolerances"),
    ],
)
def test_the_scan_finds_a_table_of_its_own(source, expected):
    assert any(expected in v for v in violations(source)), violations(source)


@pytest.mark.parametrize(
    "source",
    [
        "from tolerances import TOL",
        "GEOM = TOL['geometry_abs']",
        "DT = 0.1",
        "N = 20",
        "ACCEPTANCE = {'hover_drift_m': 0.01, 'tilt_deg': 25.0}",
        "X = np.zeros(8)",
        "def f():\n    tol = 1e-9\n    return tol",
    ],
)
def test_the_scan_leaves_the_rest_alone(source):
    assert violations(source) == []


@pytest.mark.parametrize(
    "path",
    sorted(p for p in TESTS.glob("*.py") if p.name not in EXEMPT | {TABLE.name}),
    ids=lambda p: p.name,
)
def test_no_module_keeps_a_tolerance_table_of_its_own(path):
    found = violations(path.read_text(encoding="utf-8"))
    assert not found, (
        f"{path.name}: " + "; ".join(found) + " (tolerances are entries of tests/tolerances.py, "
        "with their reasons: from tolerances import TOL)"
    )


def test_the_exempt_modules_exist():
    # An exemption outliving its module would hide a new one of the same name.
    assert all((TESTS / name).is_file() for name in EXEMPT)

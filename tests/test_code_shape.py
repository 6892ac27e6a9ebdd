"""The shape of the code: no import cycles, short functions, long calls by keyword (issue 17).

These hold the layout in place as the code changes: a new cycle, a new long
function or a kernel called with a long row of positional arguments fails here,
with the place named.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "scan2ifc"

MAX_LINES = 80
MAX_POSITIONAL = 10

# Functions over MAX_LINES that predate the rule, with their length when it came in (none left): they
# may shrink or go, never grow; a function that is not listed here must stay under the limit.
LONG_FUNCTIONS: dict[str, int] = {}


def _modules():
    return sorted(PACKAGE.rglob("*.py"))


def _is_kernel(fn: ast.FunctionDef) -> bool:
    for dec in fn.decorator_list:
        target = dec.func if isinstance(dec, ast.Call) else dec
        name = ast.unparse(target)
        if name.endswith("njit") or name.endswith("jit"):
            return True
    return False


def _functions():
    for path in _modules():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        rel = path.relative_to(ROOT).as_posix()
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                yield rel, node


def test_no_function_grows_past_the_limit():
    too_long = {}
    for rel, fn in _functions():
        if _is_kernel(fn):
            continue
        length = fn.end_lineno - fn.lineno + 1
        key = f"{rel}:{fn.name}"
        if length > max(MAX_LINES, LONG_FUNCTIONS.get(key, 0)):
            too_long[key] = length
    assert not too_long, f"functions over {MAX_LINES} lines (split them): {too_long}"


def test_no_long_row_of_positional_arguments():
    rows = []
    for path in _modules():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and len(node.args) > MAX_POSITIONAL:
                rows.append(f"{path.relative_to(ROOT)}:{node.lineno} {ast.unparse(node.func)} ({len(node.args)} positional)")
    assert not rows, "call these by keyword, so a change of argument order cannot pass silently: " + "; ".join(rows)


def test_stairs_and_design_modules_are_short():
    paths = [*(PACKAGE / "stairs").rglob("*.py"), *(PACKAGE / "design").rglob("*.py")]
    long = {p.relative_to(ROOT).as_posix(): n for p in paths if (n := len(p.read_text(encoding="utf-8").splitlines())) > 500}
    assert not long, f"modules of scan2ifc/stairs and scan2ifc/design over 500 lines: {long}"


def test_no_import_cycles():
    grimp = pytest.importorskip("grimp", reason="grimp comes with import-linter (the test extra)")
    graph = grimp.build_graph("scan2ifc")
    modules = sorted(graph.modules)
    edges = {m: {d for d in graph.find_modules_directly_imported_by(m) if d.startswith("scan2ifc")} for m in modules}
    index, low, on_stack, stack, cycles = {}, {}, set(), [], []
    counter = [0]

    def visit(v):  # Tarjan's strongly connected components, iteratively deep enough here
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for m in modules:
        if m not in index:
            visit(m)
    assert not cycles, f"import cycles: {cycles}"

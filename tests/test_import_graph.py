"""The import graph's second rule (issue 31, item 5): an import inside a function says why; and the
compiled loops' rule (item 1): every module of ``planner/fast/`` and ``sim/fast/`` mirrors a domain module.

Import circles are refused by import-linter's ``no-circles`` contract
(pyproject.toml, ``make test``'s ``lint-imports``). What a contract cannot see
is an import tucked into a function for no reason left: once no circle needs
it, it belongs at the top of the module. An import of the project's own
packages inside a function stays only with a comment beside it (on its line or
the line above) naming the cycle-free reason: an optional dependency, or a
start-up cost. Every package is checked, ``app``, ``bench`` and ``recording``
since ``app/`` was cut by role (issue 31, item 3).
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The packages checked, and every project package an import may name.
CHECKED = ("app", "bench", "recording", "planner", "perception", "backend", "sim", "drivers", "safety", "experiments",
           "training")
PROJECT = CHECKED


def _own(node: ast.Import | ast.ImportFrom) -> bool:
    if isinstance(node, ast.ImportFrom):
        return node.level > 0 or (node.module or "").split(".")[0] in PROJECT
    return any(alias.name.split(".")[0] in PROJECT for alias in node.names)


def function_imports(source: str) -> list[tuple[int, bool]]:
    """``(line, has a reason beside it)`` of each import of a project package inside a function."""
    lines = source.splitlines()
    out: list[tuple[int, bool]] = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if in_function and isinstance(child, ast.Import | ast.ImportFrom) and _own(child):
                here = lines[child.lineno - 1]
                above = lines[child.lineno - 2].strip() if child.lineno > 1 else ""
                out.append((child.lineno, "#" in here or above.startswith("#")))
            visit(child, in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef))

    visit(ast.parse(source), False)
    return out


def test_the_check_sees_an_import_in_a_function_and_its_reason() -> None:
    source = (
        "import planner\n"
        "def a():\n    from sim import world\n"
        "def b():\n    # optional dependency\n    import experiments.highway\n"
        "def c():\n    import json\n    from . import x  # start-up cost\n"
    )
    assert function_imports(source) == [(3, False), (6, True), (9, True)]


def test_every_import_inside_a_function_says_why() -> None:
    bare = [
        f"{path.relative_to(ROOT)}:{line}"
        for package in CHECKED
        for path in sorted((ROOT / package).rglob("*.py"))
        for line, reason in function_imports(path.read_text(encoding="utf-8"))
        if not reason
    ]
    assert bare == []


def test_every_compiled_module_mirrors_a_domain_module() -> None:
    """``planner/fast/X.py`` holds the compiled loops of ``planner/X.py`` (``sim/fast/`` likewise):
    a compiled module without its domain module names no home for its loops."""
    orphans = [
        f"{fast.relative_to(ROOT)}"
        for package in ("planner", "sim")
        for fast in sorted((ROOT / package / "fast").rglob("*.py"))
        if fast.name != "__init__.py" and fast.relative_to(ROOT / package / "fast") != Path("base.py")
        and not (ROOT / package / fast.relative_to(ROOT / package / "fast")).is_file()
    ]
    assert orphans == []

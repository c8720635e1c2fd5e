"""The docs say what the code does: success is the finish line, the goal term is linear,
the software e-stop is not sold as a safety function, and every file they name exists."""

from __future__ import annotations

import ast
import re
from pathlib import Path

from sim.backend import GOAL_TOLERANCE_M
from sim.scenarios import FINISH_BEFORE_GOAL_M

ROOT = Path(__file__).resolve().parents[1]
#: the paper's terminal squared goal term, written as if it were this planner's J
OLD_GOAL_TERM = re.compile(r"J\s*=\s*c1\s*\|\|x\(t_f\)\s*-\s*x_g\|\|\^2")
#: a repository path in backticks, e.g. `experiments/sweeps/figures.py` or `planner/critics/`
REPO_PATH = re.compile(
    r"`((?:app|bench|drivers|experiments|planner|sim|training|tests|docs|static)/[A-Za-z0-9_./*-]*)"
)


def test_every_repository_path_the_readme_and_docs_name_exists() -> None:
    missing = []
    for doc in (ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))):
        for match in REPO_PATH.finditer(doc.read_text()):
            path = match.group(1).rstrip(".")
            found = any(ROOT.glob(path)) if "*" in path else (ROOT / path).exists()
            if not found:
                missing.append(f"{doc.name}: {path}")
    assert not missing, missing


def test_metrics_doc_defines_success_by_the_finish_line() -> None:
    text = (ROOT / "docs" / "METRICS.md").read_text()
    row = next(line for line in text.splitlines() if line.startswith("| `success` |"))
    assert "finish line" in row and f"{FINISH_BEFORE_GOAL_M:g} m" in row
    assert "FINISH_BEFORE_GOAL_M" in row
    # 0.5 m is only the tolerance of a goal set by hand (a dashboard mission)
    assert "within 0.5 m of the goal's x" not in row
    assert f"`GOAL_TOLERANCE_M` = {GOAL_TOLERANCE_M:g} m" in row


def test_no_docstring_gives_the_squared_goal_term_as_the_planners_cost() -> None:
    offenders = []
    for package in ("planner", "sim", "app"):
        for path in sorted((ROOT / package).rglob("*.py")):
            if path == ROOT / "planner" / "config.py":
                continue  # its docstring is fixed on the branch that owns the file (issue 13, item 20)
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
                    doc = ast.get_docstring(node) or ""
                    if OLD_GOAL_TERM.search(doc):
                        offenders.append(f"{path.relative_to(ROOT)}:{getattr(node, 'name', '<module>')}")
    assert offenders == []


def test_hardware_doc_says_the_software_estop_is_not_a_safety_function() -> None:
    text = (ROOT / "docs" / "HARDWARE.md").read_text()
    assert "the software e-stop is not a safety function" in text.lower()
    section = text.split("## Emergency stop", 1)[1].split("\n## ", 1)[0]
    assert "cut motor power" in section.lower()
    assert "enable input" in section.lower()


#: a Markdown link or image target: ``[text](target)`` / ``![alt](target)``
MD_LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")


def test_every_relative_link_in_the_readme_and_docs_resolves() -> None:
    broken = []
    docs = (ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md")))
    for doc in docs:
        for match in MD_LINK.finditer(doc.read_text()):
            target = match.group(1)
            if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
                continue  # a URL (http:, mailto:) or an anchor on the same page
            path = (doc.parent / target.split("#", 1)[0]).resolve()
            if not path.exists():
                broken.append(f"{doc.relative_to(ROOT)}: {target}")
    assert not broken, broken


def test_every_design_doc_the_code_and_docs_cite_exists() -> None:
    cited = []
    for path in [ROOT / "README.md", *(ROOT / "docs").rglob("*.md")] + [
        p for pkg in ("app", "planner", "perception", "sim", "experiments", "bench", "training", "drivers", "backend")
        for p in (ROOT / pkg).rglob("*.py")
    ]:
        for name in re.findall(r"\b((?:docs/)?[A-Z][A-Z_]+\.md)\b", path.read_text()):
            target = ROOT / (name if name.startswith("docs/") else f"docs/{name}")
            if name != "README.md" and not target.exists():
                cited.append(f"{path.relative_to(ROOT)}: {name}")
    assert not cited, cited

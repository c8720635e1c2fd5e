"""Every figure's --quick sweep end to end through the CLI: CSV rows, PNG, summary, resume."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from app.cli import main
from experiments.sweeps.cli import sweep
from experiments.sweeps.figures import FIGURES, SweepOptions
from planner.registry import available_planners

#: every figure's sweep takes ~2 min together: `make test-slow` (issue 34: make test within 10 min)
pytestmark = pytest.mark.slow

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
RUNS = [("laned", "peekpass"), ("length", "peekpass"), ("social", "peekpass"), ("speed", "peekpass"),
        ("demos", "peekpass"), ("occlusion", "peekpass"), ("laned", "highway")]


@pytest.fixture(scope="module")
def quick_out(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("quick")
    for figure, env in RUNS:
        code = main(["sweep", "--figure", figure, "--quick", "--workers", "2", "--env", env, "--out", str(out)])
        assert code == 0, f"{figure} ({env}) exited {code}"
    return out


def _expected(figure: str, env: str) -> int:
    planners = set(available_planners())
    return sum(1 for c in FIGURES[figure].build(SweepOptions(quick=True, env=env)) if c.planner in planners)


@pytest.mark.parametrize("figure, env", RUNS)
def test_quick_figure_writes_csv_png_and_summary(quick_out: Path, figure: str, env: str) -> None:
    stem = figure if env == "peekpass" else f"{figure}-{env}"
    with (quick_out / f"{stem}.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == _expected(figure, env) > 0
    assert len({r["config_hash"] for r in rows}) == len(rows)
    for row in rows:
        assert row["error"] == ""
        assert row["env"] == env and row["seed"] != "" and row["scenario"] and row["planner"]
        assert float(row["elapsed_s"]) > 0 and float(row["avg_speed"]) >= 0
    png = (quick_out / f"{stem}.png").read_bytes()
    assert png.startswith(PNG_MAGIC) and len(png) > 5000
    text = (quick_out / f"{stem}.md").read_text()
    assert "Paper:" in text and f"Episodes: {len(rows)} ran" in text


def test_rerunning_a_quick_figure_reuses_every_episode(quick_out: Path) -> None:
    out = sweep("speed", SweepOptions(quick=True), quick_out, progress=False)
    assert out.report.ran == 0 and out.report.reused == len(out.report.outcomes) > 0

"""Sweep figures keep their legends off the data (issue 28: the quick occlusion figure's legend hid bars).

Each figure is drawn from hand-made rows whose bars and lines fill their
panels (every episode a success, so the success bars reach the top); its
legend's box, once drawn, must not overlap any axes' data area.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.transforms import Bbox

from experiments.sweeps import plots
from experiments.sweeps.figures import FIGURES, OCCLUSION_PLANNERS, SweepOptions

SPEEDS = (0.5, 1.0, 1.5)


def _row(scenario: str, planner: str, seed: int, speed: float, **extra: Any) -> dict[str, Any]:
    k = (seed % 7) * 0.1 + speed
    return {"scenario": scenario, "planner": planner, "seed": seed, "human_speed_mps": speed, "success": True,
            "outcome": "success", "time_to_goal_s": 10.0 + k, "avg_speed": 1.0 + k, "path_length_m": 20.0,
            "collisions_human": 0, "collisions_wall": 0, "hidden_collisions": 0, "hidden_ps_entries": 1,
            "late_detections": 2, "late_conflicts": 1, "blind_overspeed": 0.5 + k, "human_path_changes": 2,
            "personal_space_violations": 1, "rear_dodges": 1, "panic_dodges": 1, "rear_walkers": "legacy",
            "maneuver_timeline": "CRUISE:2.0 FOLLOW:1.0 PEEK:1.5 PASS:3.0 MERGE:1.0", "param_c1": 1.0,
            "param_c3": 1.0, **extra}


def _occlusion_rows() -> list[dict[str, Any]]:
    """The quick occlusion sweep's episodes (four scenes, seven planners), all successes."""
    return [_row(c.scenario, c.planner, c.seed, 0.5) for c in FIGURES["occlusion"].build(SweepOptions(quick=True))]


def _grid(scenarios: Sequence[str], planners: Sequence[str], **extra: Any) -> list[dict[str, Any]]:
    return [_row(s, p, seed, v, **extra) for s in scenarios for p in planners for seed in (1000, 1001)
            for v in SPEEDS]


def _laned_rows() -> list[dict[str, Any]]:
    rows = [_row("laned", "peek", seed, 1.0, param_c3=c3) for c3 in (0.1, 1.0, 10.0) for seed in (1000, 1001)]
    return rows + [_row("laned", "blind", seed, 1.0, param_c3=0.0) for seed in (1000, 1001)]


FIGURE_ROWS: dict[str, tuple[Callable[..., Figure], Callable[[], list[dict[str, Any]]]]] = {
    "occlusion": (plots.occlusion_figure, _occlusion_rows),
    "laned": (lambda rows: plots.laned_figure(rows, "R1"), _laned_rows),
    "length": (plots.length_figure, lambda: _grid(("hallway-25", "hallway-50"), OCCLUSION_PLANNERS)),
    "social": (plots.social_figure, lambda: _grid(("hallway-25", "hallway-50", "hallway-100"), OCCLUSION_PLANNERS)),
    "speed": (plots.speed_figure, lambda: _grid(("hallway-50",), ("peek", "nopeek", "blind"))),
    "demos": (plots.demos_figure, lambda: _grid(("demo-follow", "demo-oncoming"), ("peek",))[:4]),
    "emergence": (plots.emergence_figure, lambda: [
        {**r, "hold_m": hold, "at_fault_contacts": int(hold < 2.0)}
        for hold in (1.0, 3.0) for r in _grid(("emerge-door", "emerge-cross"), ("peek", "blind"))]),
    "rear": (plots.rear_figure, lambda: _grid(("hallway-50",), ("peek+rear-none", "peek+rear-yield"))
             + _grid(("hallway-50",), ("peek+rear-none", "peek+rear-yield"), rear_walkers="blind")),
}


def _overlap(a: Bbox, b: Bbox) -> float:
    """Area [px^2] the two boxes share."""
    w = min(a.x1, b.x1) - max(a.x0, b.x0)
    h = min(a.y1, b.y1) - max(a.y0, b.y0)
    return max(0.0, w) * max(0.0, h)


@pytest.mark.parametrize("name", sorted(FIGURE_ROWS))
def test_no_legend_covers_an_axes_data_area(name: str) -> None:
    make, rows = FIGURE_ROWS[name]
    fig = make(rows())
    FigureCanvasAgg(fig).draw()
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    assert len(legends) == 1, f"{name}: {len(legends)} legends"
    box = legends[0].get_window_extent(renderer)
    assert box.width > 0 and box.height > 0
    fig_box = fig.bbox
    assert fig_box.x0 <= box.x0 and box.x1 <= fig_box.x1 and fig_box.y0 <= box.y0 and box.y1 <= fig_box.y1
    for ax in fig.axes:
        assert _overlap(box, ax.get_window_extent(renderer)) == 0.0, f"{name}: the legend covers {ax.get_title()!r}"


def test_the_occlusion_legend_names_every_planner_once() -> None:
    fig = plots.occlusion_figure(_occlusion_rows())
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == [name for name, _ in plots._by_planner(_occlusion_rows())]
    assert sorted(t.get_text() for t in legend.get_texts()) == sorted(OCCLUSION_PLANNERS)

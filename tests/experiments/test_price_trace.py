"""The price-of-safety trace (experiments.price_trace): scenes rebuilt with fewer people, and its figure."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from experiments import price_trace


def test_the_rebuilt_scenes_keep_their_walls_and_drop_the_people() -> None:
    assert price_trace.empty_doorways(0).placed == ()
    assert all(price_trace.empty(name, 0).placed == () for name in ("crossing", "blind-corner"))
    roles = [h.role for h in price_trace.lead_only(0, 1.0).placed]
    assert roles == ["lead"]


def test_shipped_runs_carry_the_bound_and_raw_runs_do_not(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "price.png"
    assert price_trace.main(["--out", str(out), "--max-time", "2"]) == 0
    assert out.stat().st_size > 10_000
    text = capsys.readouterr().out
    assert text.count("peek shipped") == 2 and text.count("blind raw") == 2
    shipped = price_trace.trace(price_trace.empty_doorways(0), 0, raw=False, max_time_s=2.0)
    raw = price_trace.trace(price_trace.empty_doorways(0), 0, raw=True, max_time_s=2.0)
    assert shipped.x_m.size == shipped.bound_mps.size > 0
    assert np.all(np.isfinite(shipped.bound_mps)) and np.all(np.isnan(raw.bound_mps))
    assert np.all(shipped.bound_mps <= 3.0 + 1e-9)


def test_the_table_adds_the_other_emptied_scenes_and_each_walker_speed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert price_trace.main(["--out", str(tmp_path / "p.png"), "--max-time", "0.5", "--table"]) == 0
    lines = capsys.readouterr().out.splitlines()
    titles = [line.split(":")[0] for line in lines]
    assert titles[:2] == ["crossing, nobody in it", "blind-corner, nobody in it"]
    assert titles[2:5] == [f"occluded-oncoming, the {v:g} m/s walker ahead only" for v in (0.5, 1.0, 1.5)]
    assert len(lines) == 7

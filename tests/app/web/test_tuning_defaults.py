"""The tuning workbench's defaults give a first plot that tells the settings apart, on every scenario (issue 28).

``GET /api/tuning`` serves the starting job the page fills its form with,
and ``GET /api/tuning/{id}`` without measures plots the first default measure
whose points take two distinct values or more. On ``overtake`` nobody is ever
hidden, so the late detections the plot used to show were 0 for every
setting: a flat line. Real jobs run here: the workbench's defaults on
``overtake``, the defaults cut to each range's two ends (the quickest grid
the form takes with these parameters) on a few scenarios, and on every
scenario in a ``slow`` test.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.runtime.loop import Runtime
from app.web.main import create_app
from experiments.tuning.pareto import DEFAULT_SAFETY, Episode, choose_measures, distinct_values
from sim.scenarios import SCENARIOS
from tests.app.conftest import fast_settings, wait_for
from tests.app.fakes import GoalPlanner, HallwayBackend


@pytest.fixture
def client(tmp_path: Path) -> Iterator[TestClient]:
    runtime = Runtime(fast_settings(data_dir=tmp_path, demo=False), backend=HallwayBackend(), planner=GoalPlanner())
    with TestClient(create_app(runtime.settings, runtime=runtime)) as test_client:
        yield test_client


def _defaults(client: TestClient) -> dict[str, Any]:
    defaults: dict[str, Any] = client.get("/api/tuning").json()["defaults"]
    return defaults


def _quick(defaults: dict[str, Any]) -> list[dict[str, Any]]:
    """The default ranges cut to their two ends."""
    return [{**r, "n": 2} for r in defaults["ranges"]]


def _first_plot(client: TestClient, scenario: str, ranges: list[dict[str, Any]], seeds: list[int],
                timeout_s: float = 280.0) -> dict[str, Any]:
    started = client.post("/api/tuning", json={"scenario": scenario, "ranges": ranges, "seeds": seeds})
    assert started.status_code == 201, started.text
    job_id = started.json()["id"]
    seen: dict[str, Any] = {}

    def done() -> bool:
        seen.clear()
        seen.update(client.get(f"/api/tuning/{job_id}").json())
        return seen["status"] in ("succeeded", "failed")

    wait_for(done, timeout_s=timeout_s, step_s=0.5)
    assert seen["status"] == "succeeded" and seen["failed"] == 0, seen["error"]
    return seen


def _distinct(job: dict[str, Any], axis: str) -> int:
    return distinct_values([p[axis]["mean"] for p in job["points"]])


def test_the_workbench_defaults_are_served(client: TestClient) -> None:
    defaults = _defaults(client)
    assert [r["name"] for r in defaults["ranges"]] == ["alpha_peek", "eps_peek"]
    assert defaults["seeds"] == [0, 1]
    assert defaults["safety_measures"][0] == "late_detections" and "min_distance_m" in defaults["safety_measures"]
    measures = client.get("/api/tuning").json()
    assert set(defaults["safety_measures"]) == {m["name"] for m in measures["safety_measures"]}
    assert set(defaults["progress_measures"]) == {m["name"] for m in measures["progress_measures"]}


@pytest.mark.slow  # ~60 s: `make test-slow` (issue 34: make test within 10 min)
def test_the_default_job_on_overtake_plots_more_than_a_flat_line(client: TestClient) -> None:
    defaults = _defaults(client)
    job = _first_plot(client, "overtake", defaults["ranges"], defaults["seeds"])
    assert len(job["points"]) == 12 and all(p["episodes"] == 2 for p in job["points"])
    assert _distinct(job, "safety") >= 2 and _distinct(job, "progress") >= 2
    # what the first plot showed before: late detections, 0 for every setting
    flat = client.get(f"/api/tuning/{job['id']}", params={"safety": "late_detections"}).json()
    assert _distinct(flat, "safety") == 1 and job["safety_measure"]["name"] != "late_detections"
    # seeds 0 and 1 are two episodes: the seed spread of a point is not a dot
    assert any(p["progress"]["lo"] < p["progress"]["hi"] or p["safety"]["lo"] < p["safety"]["hi"]
               for p in job["points"])


@pytest.mark.slow  # both scenarios are also cases of the every-scenario test below
@pytest.mark.parametrize("scenario", ["overtake", "crossing"])
def test_a_quick_default_job_plots_two_values_or_more(client: TestClient, scenario: str) -> None:
    defaults = _defaults(client)
    job = _first_plot(client, scenario, _quick(defaults), defaults["seeds"])
    assert len(job["points"]) == 4
    assert _distinct(job, "safety") >= 2 and _distinct(job, "progress") >= 2, job["safety_measure"]
    # the choice is the first default measure that tells the settings apart
    name = job["safety_measure"]["name"]
    for earlier in DEFAULT_SAFETY[: DEFAULT_SAFETY.index(name)]:
        view = client.get(f"/api/tuning/{job['id']}", params={"safety": earlier}).json()
        assert _distinct(view, "safety") == 1, earlier
    picked = client.get(f"/api/tuning/{job['id']}", params={"safety": "collisions", "progress": "avg_speed"}).json()
    assert (picked["safety_measure"]["name"], picked["progress_measure"]["name"]) == ("collisions", "avg_speed")


@pytest.mark.slow
@pytest.mark.timeout(900)  # blind-corner's episodes run to their 60 s limit: about 3 min on a loaded 2-core machine
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_every_scenario_has_a_first_plot_with_two_values_or_more(client: TestClient, scenario: str) -> None:
    defaults = _defaults(client)
    job = _first_plot(client, scenario, _quick(defaults), defaults["seeds"], timeout_s=850.0)
    assert _distinct(job, "safety") >= 2 and _distinct(job, "progress") >= 2, (scenario, job["safety_measure"])


def _episode(alpha: float, seed: int, **metrics: Any) -> Episode:
    return Episode(setting={"alpha_peek": alpha}, seed=seed, human_speed_mps=None,
                   metrics={"success": True, "time_to_goal_s": 10.0, **metrics}, max_time_s=60.0)


def test_the_measures_are_the_first_defaults_that_tell_settings_apart() -> None:
    flat = {"late_detections": 0, "blind_overspeed": 0.0, "hidden_ps_entries": 0, "personal_space_violations": 1,
            "hidden_collisions": 0, "collisions_human": 0, "collisions_wall": 0}
    episodes = [_episode(0.1, 0, **flat, min_distance_m=0.5), _episode(0.1, 1, **flat, min_distance_m=0.7),
                _episode(0.5, 0, **{**flat, "time_to_goal_s": 12.0}, min_distance_m=0.9),
                _episode(0.5, 1, **flat, min_distance_m=0.9)]
    x, y = choose_measures(episodes)
    assert (x.name, y.name) == ("time_to_goal_s", "min_distance_m")  # means 0.6 and 0.9
    # the leap-blind measure wins as soon as it varies
    episodes[0] = _episode(0.1, 0, **{**flat, "late_detections": 2}, min_distance_m=0.5)
    assert choose_measures(episodes)[1].name == "late_detections"
    # a point's seeds may differ while the settings' means do not: that is a flat line still
    same = [_episode(0.1, 0, **flat, min_distance_m=0.5), _episode(0.1, 1, **flat, min_distance_m=0.7),
            _episode(0.5, 0, **flat, min_distance_m=0.7), _episode(0.5, 1, **flat, min_distance_m=0.5)]
    x, y = choose_measures(same)
    assert (x.name, y.name) == ("time_to_goal_s", "late_detections")  # nothing tells them apart: the first
    assert choose_measures(same, "avg_speed", "collisions")[1].name == "collisions"
    assert distinct_values([0.1 + 0.2, 0.3]) == 1 and distinct_values([]) == 0

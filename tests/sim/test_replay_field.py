"""The protocol variant ``unseen-field/1``: outside a recording's annotated field the robot's sensors see nothing.

The field (``sim.field``) is the convex hull of every annotated position grown by a margin; a plaza scenario
built with ``outside_field="unseen"`` carries it (``ReplayScene.unseen_outside``) and ``SimBackend`` marks
the cells outside it unseen and leaves people outside it out of the rays. The default stays the visible plaza.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from planner.config import PlannerParams
from planner.failsafe import FailsafeLimits, travel_time_field
from planner.state import Observation
from sim.backend import SimBackend
from sim.field import AnnotatedField, annotated_field
from sim.replay import ReplayError, plaza_offset, plaza_scenario, read_recording
from sim.scene import Scenario


def test_field_is_the_hull_grown_by_its_margin() -> None:
    pts = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 2.0], [0.0, 2.0], [2.0, 1.0], [1.0, 0.5]])
    f = annotated_field(pts, 0.5)
    assert sorted(f.vertices_W) == [(0.0, 0.0), (0.0, 2.0), (4.0, 0.0), (4.0, 2.0)]
    probe = np.array([[2.0, 1.0], [4.4, 1.0], [4.6, 1.0], [2.0, -0.49], [2.0, -0.51], [4.3, 2.3], [4.4, 2.4]])
    np.testing.assert_allclose(f.distance_m(probe), [0.0, 0.4, 0.6, 0.49, 0.51, np.hypot(0.3, 0.3), np.hypot(0.4, 0.4)])
    assert f.contains(probe).tolist() == [True, True, False, True, False, True, False]
    assert f.contains(probe.reshape(7, 1, 2)).shape == (7, 1)
    with pytest.raises(ValueError, match="span no area"):
        annotated_field(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]), 0.5)
    with pytest.raises(ValueError, match=">= 0"):
        AnnotatedField(f.vertices_W, -0.1)


def _square_plaza(tmp_path: Path) -> Path:
    """The robot's person 1 walks 8 m along y = 0 in 8.8 s; 2 stands at (4, 3), 3 at (4, -3): a 8 m x 6 m field."""
    rows = [f"{k * 10} 1 {k * 8.0 / 22:.4f} 0.0" for k in range(23)]
    rows += [f"{k * 10} 2 4.0 3.0" for k in range(23)]
    rows += [f"{k * 10} 3 4.0 -3.0" for k in range(23)]
    path = tmp_path / "square.txt"
    path.write_text("\n".join(rows) + "\n")
    return path


def _cell(obs: Observation, xy: tuple[float, float]) -> bool:
    row, col = obs.grid.world_to_cell(np.array(xy, dtype=float))
    return bool(obs.visible[int(row), int(col)])


def test_the_default_plaza_is_visible_and_the_unseen_variant_carries_the_field(tmp_path: Path) -> None:
    rec = read_recording(_square_plaza(tmp_path))
    visible = plaza_scenario(rec, 1)
    assert visible.replay is not None and visible.replay.unseen_outside is None
    unseen = plaza_scenario(rec, 1, outside_field="unseen", field_margin_m=0.5)
    assert unseen.replay is not None and unseen.replay.unseen_outside is not None
    dx, dy = plaza_offset(rec)[0]
    # The hull of everyone's positions, the replaced person's included, in the world frame.
    corners = sorted(unseen.replay.unseen_outside.vertices_W)
    expected = sorted([(dx, dy), (8.0 + dx, dy), (4.0 + dx, 3.0 + dy), (4.0 + dx, -3.0 + dy)])
    np.testing.assert_allclose(np.array(corners), np.array(expected), atol=1e-9)
    assert unseen.replay.unseen_outside.margin_m == 0.5
    # Nothing else of the scenario changes.
    assert dataclasses.replace(unseen, replay=visible.replay) == visible
    with pytest.raises(ReplayError, match="outside_field"):
        plaza_scenario(rec, 1, outside_field="dark")
    with pytest.raises(ReplayError, match=">= 0"):
        plaza_scenario(rec, 1, outside_field="unseen", field_margin_m=-1.0)


def test_cells_outside_the_field_are_unseen_and_inside_seen_as_before(tmp_path: Path) -> None:
    rec = read_recording(_square_plaza(tmp_path))
    dx, dy = plaza_offset(rec)[0]
    before = SimBackend(plaza_scenario(rec, 1)).observe()
    after = SimBackend(plaza_scenario(rec, 1, outside_field="unseen", field_margin_m=0.5)).observe()
    # Behind the robot's start (x < -0.5) and beside the field: seen on the visible plaza, unseen now.
    for xy in ((-1.0 + dx, dy), (-2.0 + dx, 1.0 + dy), (1.0 + dx, -2.5 + dy)):
        assert _cell(before, xy) and not _cell(after, xy)
    # Inside the field (within 0.5 m of the hull): seen in both, and the grids agree there.
    for xy in ((-0.4 + dx, dy), (2.0 + dx, 0.5 + dy), (4.0 + dx, 2.0 + dy)):
        assert _cell(before, xy) and _cell(after, xy)
    field = plaza_scenario(rec, 1, outside_field="unseen", field_margin_m=0.5).replay
    assert field is not None and field.unseen_outside is not None
    xs, ys = after.grid.cell_centres()
    cells = field.unseen_outside.contains(np.stack(np.meshgrid(xs, ys), axis=-1))
    np.testing.assert_array_equal(after.visible, before.visible & cells)
    # People inside the field are seen as before.
    assert sorted(t.track_id for t in after.tracks) == sorted(t.track_id for t in before.tracks) == [2, 3]


def _with_field(sc: Scenario, corners: tuple[tuple[float, float], ...], margin_m: float) -> Scenario:
    assert sc.replay is not None
    return dataclasses.replace(sc, replay=dataclasses.replace(sc.replay, unseen_outside=AnnotatedField(corners, margin_m)))


def test_a_person_outside_the_field_is_not_there_for_the_sensors(tmp_path: Path) -> None:
    rec = read_recording(_square_plaza(tmp_path))
    dx, dy = plaza_offset(rec)[0]
    base = plaza_scenario(rec, 1)
    # A field holding the robot's line and person 3 (at y = -3) but not person 2 (at y = +3).
    corners = ((dx, dy - 3.0), (8.0 + dx, dy - 3.0), (8.0 + dx, dy + 1.0), (dx, dy + 1.0))
    obs = SimBackend(_with_field(base, corners, 0.5)).observe()
    assert [t.track_id for t in obs.tracks] == [3]
    assert not _cell(obs, (4.0 + dx, 3.0 + dy))
    # No ray stopped at person 2: no laser return near their body (on the visible plaza there are).
    near_2 = np.hypot(obs.laser_W[:, 0] - (4.0 + dx), obs.laser_W[:, 1] - (3.0 + dy)) < 0.3
    assert not near_2.any()
    plain = SimBackend(base).observe()
    assert (np.hypot(plain.laser_W[:, 0] - (4.0 + dx), plain.laser_W[:, 1] - (3.0 + dy)) < 0.3).any()
    assert sorted(t.track_id for t in plain.tracks) == [2, 3]


def test_unseen_outside_the_field_is_where_the_failsafe_puts_hidden_people(tmp_path: Path) -> None:
    rec = read_recording(_square_plaza(tmp_path))
    params = PlannerParams()
    found = []
    for sc in (plaza_scenario(rec, 1), plaza_scenario(rec, 1, outside_field="unseen", field_margin_m=1.0)):
        obs = SimBackend(sc).observe()
        limits = FailsafeLimits.from_params(params, obs.v_max_mps, obs.robot_radius_m, obs.brake_mps2)
        field = travel_time_field(obs, limits)
        xs, _ys = field.grid.cell_centres()
        behind = bool(field.sources[:, xs < obs.robot.x_m - 1.0].any())
        found.append((behind, float(field.at(np.array([obs.robot.x_m, obs.robot.y_m])))))
    (visible_behind, visible_t), (unseen_behind, unseen_t) = found
    # The visible plaza hides nobody behind the start (its only hidden space is in people's shadows, far off);
    # the unseen field's edge 1 m behind the robot does: a hidden person could touch the robot's disc there
    # within about (1 m - contact) / 1.5 m/s.
    assert not visible_behind and visible_t == np.inf
    assert unseen_behind and 0.0 < unseen_t < 1.0

"""The fail-safe's travel-time field and admissibility test (planner.failsafe), on analytic cases.

The field must be a lower bound of the true travel time of a hidden person (any
lower bound is sound, a larger one is not): it is checked against the exact
shortest path of a point (which is never longer than a body's, so a field below
it is below the body's too) around rectangular walls, by a visibility graph over
the walls' corners, in an open field, through a gap in a wall and round a
corridor bend.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.config import PlannerParams
from planner.failsafe import (
    GRID_STEP_SCALE,
    REAPPEAR_GAP_S,
    EmergenceMemory,
    Failsafe,
    FailsafeLimits,
    MapClearance,
    check_motion,
    check_paths,
    contingency_paths,
    geodesic_distance,
    geodesic_distance_reference,
    speed_bound_mps,
    travel_time_field,
)
from planner.fast import base as kernels
from planner.fast import failsafe as fast_failsafe
from planner.primitives import V
from planner.state import Command, GridSpec, HumanTrack, Observation, RobotState

Rect = tuple[float, float, float, float]
RES = 0.05


def _limits(**changes: float) -> FailsafeLimits:
    return FailsafeLimits.from_params(PlannerParams(**changes), v_max_mps=3.0, robot_radius_m=0.3)


def _observation(size_m: float, rects: tuple[Rect, ...], robot_xy: tuple[float, float],
                 visible: np.ndarray | None = None) -> Observation:
    """A square map of walls ``rects`` ``(x0, x1, y0, y1)`` [m] (a cell is a wall when its centre
    is in one), everything seen unless ``visible`` says otherwise."""
    n = int(round(size_m / RES))
    grid = GridSpec(0.0, 0.0, RES, n, n)
    xs, ys = grid.cell_centres()
    occupied = np.zeros((n, n), dtype=bool)
    for x0, x1, y0, y1 in rects:
        occupied |= ((xs[None, :] > x0) & (xs[None, :] < x1)) & ((ys[:, None] > y0) & (ys[:, None] < y1))
    return Observation(
        time_s=0.0,
        robot=RobotState(robot_xy[0], robot_xy[1], 0.0),
        goal_W=None,
        tracks=(),
        grid=grid,
        static_occupied=occupied,
        visible=np.ones((n, n), dtype=bool) if visible is None else visible,
    )


def _blocks(rect: Rect, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Whether the segments ``a -> b`` ``(N, 2)`` cross the open rectangle (Liang-Barsky)."""
    x0, x1, y0, y1 = rect[0] + 1e-9, rect[1] - 1e-9, rect[2] + 1e-9, rect[3] - 1e-9
    d = b - a
    lo, hi = np.zeros(len(a)), np.ones(len(a))
    ok = np.ones(len(a), dtype=bool)
    for p, q in ((-d[:, 0], a[:, 0] - x0), (d[:, 0], x1 - a[:, 0]), (-d[:, 1], a[:, 1] - y0), (d[:, 1], y1 - a[:, 1])):
        parallel = np.abs(p) < 1e-15
        ok &= ~(parallel & (q < 0))
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(parallel, 0.0, q / np.where(parallel, 1.0, p))
        lo = np.where(~parallel & (p < 0), np.maximum(lo, r), lo)
        hi = np.where(~parallel & (p > 0), np.minimum(hi, r), hi)
    return ok & (lo < hi)


def _free_segment(rects: tuple[Rect, ...], a: np.ndarray, b: np.ndarray) -> np.ndarray:
    clear = np.ones(len(a), dtype=bool)
    for rect in rects:
        clear &= ~_blocks(rect, a, b)
    return clear


def _geodesic(rects: tuple[Rect, ...], source: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Exact shortest path length of a point from ``source`` to each of ``points`` around ``rects``."""
    corners = np.array([(x, y) for x0, x1, y0, y1 in rects for x in (x0, x1) for y in (y0, y1)]).reshape(-1, 2)
    nodes = np.vstack([source[None, :], corners])
    n = len(nodes)
    dist = np.full(n, np.inf)
    dist[0] = 0.0
    done = np.zeros(n, dtype=bool)
    for _ in range(n):  # Dijkstra over the visibility graph of the corners
        i = int(np.argmin(np.where(done, np.inf, dist)))
        if not np.isfinite(dist[i]):
            break
        done[i] = True
        seen = _free_segment(rects, np.repeat(nodes[i][None, :], n, axis=0), nodes)
        dist = np.where(seen, np.minimum(dist, dist[i] + np.linalg.norm(nodes - nodes[i], axis=1)), dist)
    out = np.full(len(points), np.inf)
    for i in range(n):
        if np.isfinite(dist[i]):
            seen = _free_segment(rects, np.repeat(nodes[i][None, :], len(points), axis=0), points)
            out = np.where(seen, np.minimum(out, dist[i] + np.linalg.norm(points - nodes[i], axis=1)), out)
    return out


def _clearance(rects: tuple[Rect, ...], points: np.ndarray) -> np.ndarray:
    out = np.full(len(points), np.inf)
    for x0, x1, y0, y1 in rects:
        dx = np.maximum(np.maximum(x0 - points[:, 0], points[:, 0] - x1), 0.0)
        dy = np.maximum(np.maximum(y0 - points[:, 1], points[:, 1] - y1), 0.0)
        out = np.minimum(out, np.hypot(dx, dy))
    return out


#: Walls round an 8 m map (a free edge of the map would be a source: anyone may stand beyond it).
FRAME: tuple[Rect, ...] = ((0.0, 8.0, 0.0, 0.2), (0.0, 8.0, 7.8, 8.0), (0.0, 0.2, 0.0, 8.0), (7.8, 8.0, 0.0, 8.0))
#: name -> (map size [m], walls, the hidden person's start).
CASES: dict[str, tuple[float, tuple[Rect, ...], tuple[float, float]]] = {
    "open field": (8.0, FRAME, (4.02, 3.97)),
    "wall with a gap": (8.0, FRAME + ((3.9, 4.1, 0.0, 3.4), (3.9, 4.1, 4.4, 8.0)), (2.53, 1.21)),
    "corridor bend": (8.0, FRAME + ((0.0, 5.0, 2.5, 8.0), (0.0, 8.0, 0.0, 0.5), (7.0, 8.0, 0.0, 8.0)), (3.31, 1.52)),
}


@pytest.mark.parametrize("case", list(CASES))
def test_the_field_is_a_lower_bound_of_the_true_travel_time_and_not_far_below_it(case: str) -> None:
    size, rects, start = CASES[case]
    limits = _limits()
    source = np.array(start)
    obs = _observation(size, rects, (4.0, 4.0))
    field = travel_time_field(obs, limits, emerged_W=source[None, :])
    rng = np.random.default_rng(7)
    points = rng.uniform(0.0, size, size=(20000, 2))
    points = points[_clearance(rects, points) >= limits.robot_radius_m]
    true_s = np.maximum(0.0, _geodesic(rects, source, points) - limits.contact_m) / limits.speed_bound_mps
    grid_s = field.at(points)
    cap = field.cap_s
    inside = field.grid.contains(points)
    assert inside.mean() > 0.5
    # A lower bound wherever it is defined (T = inf beyond the cap means "not within it").
    low, high = np.minimum(grid_s[inside], cap), np.minimum(true_s[inside], cap)
    assert np.all(low <= high + 1e-9)
    # And not much below: the scaled steps lose at most 8 % of a distance, the offset and the
    # snapping of the two ends to their cells' centres one cell diagonal each.
    loss_m = 2.0 * limits.offset_m + (1.0 - GRID_STEP_SCALE) * limits.contact_m
    assert np.all(low >= GRID_STEP_SCALE * high - loss_m / limits.speed_bound_mps - 1e-9)
    assert np.any(np.isclose(low, cap)) and np.any(low < 0.5 * cap)


def test_the_straight_line_bound_holds_in_the_open_field_whatever_the_resolution() -> None:
    for res in (0.05, 0.1, 0.2):
        limits = _limits(failsafe_resolution_m=res)
        source = np.array([4.13, 3.88])
        field = travel_time_field(_observation(8.0, FRAME, (4.0, 4.0)), limits, emerged_W=source[None, :])
        points = np.random.default_rng(3).uniform(1.0, 7.0, size=(5000, 2))
        line = np.maximum(0.0, np.linalg.norm(points - source, axis=1) - limits.contact_m) / limits.speed_bound_mps
        assert np.all(np.minimum(field.at(points), field.cap_s) <= np.minimum(line, field.cap_s) + 1e-9)


def test_a_source_needs_unseen_space_a_whole_body_fits_in() -> None:
    """An unseen pocket smaller than a body hides no one; one a body fits in is a source."""
    limits = _limits()
    for pocket_m, hides in ((0.2, False), (0.35, True)):
        obs = _observation(8.0, FRAME, (2.0, 4.0))
        xs, ys = obs.grid.cell_centres()
        pocket = np.hypot(xs[None, :] - 5.0, ys[:, None] - 4.0) <= pocket_m
        obs = _observation(8.0, FRAME, (2.0, 4.0), visible=~pocket)
        field = travel_time_field(obs, limits)
        assert bool(field.sources.any()) is hides
        near = field.at(np.array([[5.0 - limits.contact_m - 0.3, 4.0]]))[0]
        if hides:  # 0.3 m from contact: reachable within 0.2 s, and the bound says no later
            assert near <= 0.3 / limits.speed_bound_mps + 1e-9
        else:
            assert math.isinf(near)


def test_walls_and_tracked_bodies_are_not_hidden_space() -> None:
    limits = _limits()
    # Unseen, but all wall: nobody stands in a wall.
    wall = (4.0, 6.0, 3.0, 5.0)
    obs = _observation(8.0, FRAME + (wall,), (2.0, 4.0))
    unseen = obs.static_occupied.copy()
    field = travel_time_field(_observation(8.0, FRAME + (wall,), (2.0, 4.0), visible=~unseen), limits)
    assert not field.sources.any()
    # Unseen cells under a tracked human's body are the human, not a hiding place.
    xs, ys = obs.grid.cell_centres()
    body = np.hypot(xs[None, :] - 5.0, ys[:, None] - 4.0) <= 0.3
    track = HumanTrack(1, np.array([5.0, 4.0]), np.zeros(2), np.array([[5.0, 4.0]]), 0.1, 0.3)
    seen = _observation(8.0, FRAME, (2.0, 4.0), visible=~body)
    tracked = Observation(**{**seen.__dict__, "tracks": (track,)})
    assert travel_time_field(seen, limits).sources.any()
    assert not travel_time_field(tracked, limits).sources.any()


def test_people_off_the_map_are_sources_at_its_free_edge_where_it_is_not_seen() -> None:
    limits = _limits()
    corridor = ((0.0, 8.0, 0.0, 3.0), (0.0, 8.0, 5.0, 8.0), (0.0, 0.2, 0.0, 8.0))  # open at x = 8
    seen = _observation(8.0, corridor, (6.5, 4.0))
    assert not travel_time_field(seen, limits).sources.any()  # a body beyond a seen edge would be seen
    xs, _ = seen.grid.cell_centres()
    unseen_edge = np.broadcast_to(xs[None, :] < 7.9, seen.visible.shape)
    field = travel_time_field(_observation(8.0, corridor, (6.5, 4.0), visible=unseen_edge), limits)
    t = field.at(np.array([[7.5, 4.0], [3.5, 4.0]]))
    assert t[0] < 0.3 and math.isinf(t[1])


def test_emerged_humans_stay_sources_for_the_hold_then_stop_being_sources() -> None:
    memory = EmergenceMemory()

    def seen_at(x_m: float) -> tuple[HumanTrack, ...]:
        return (HumanTrack(4, np.array([x_m, 1.0]), np.zeros(2), np.array([[x_m, 1.0]]), 0.1),)

    ticks = [round(0.1 * k, 1) for k in range(60)]
    hidden = {t for t in ticks if 2.5 <= t < 3.0 or 4.5 <= t < 4.8}  # hidden 0.5 s, then 0.3 s
    out = {t: memory.update(t, () if t in hidden else seen_at(3.0 + t), 2.0) for t in ticks}
    # First seen at 0: a source where it is seen (last seen while hidden) until 2 s later.
    assert out[0.0].tolist() == [[3.0, 1.0]] and out[1.0].tolist() == [[4.0, 1.0]]
    assert out[1.9].shape == (1, 2) and out[2.0].shape == (0, 2)
    assert out[2.4].shape == (0, 2) and out[2.7].shape == (0, 2)
    # Seen again after 0.5 s hidden (REAPPEAR_GAP_S): a source again for 2 s, also while hidden.
    assert REAPPEAR_GAP_S == 0.5
    assert out[3.0].tolist() == [[6.0, 1.0]] and out[4.6].tolist() == [[7.4, 1.0]]
    # Hidden for 0.3 s only: not "seen again"; the hold from 3.0 runs out at 5.0.
    assert out[4.9].shape == (1, 2) and out[5.0].shape == (0, 2) and out[5.9].shape == (0, 2)
    # A new episode (time goes back) starts afresh: first seen again.
    assert memory.update(0.0, seen_at(1.0), 2.0).tolist() == [[1.0, 1.0]]


def test_the_profile_may_lower_the_braking_limit_and_a_deploy_floor_raise_the_speed_bound() -> None:
    params = PlannerParams(hidden_speed_bound_mps=1.5)
    assert FailsafeLimits.from_params(params, 3.0, 0.3, brake_mps2=1.0).motion.a_brake_mps2 == 1.0
    assert FailsafeLimits.from_params(params, 3.0, 0.3, brake_mps2=5.0).motion.a_brake_mps2 == 2.0
    assert FailsafeLimits.from_params(params, 3.0, 0.3, speed_floor_mps=2.0).speed_bound_mps == 2.0
    assert FailsafeLimits.from_params(params, 3.0, 0.3, speed_floor_mps=1.0).speed_bound_mps == 1.5


def test_a_contingency_holds_the_tick_then_brakes_at_the_limit_to_rest() -> None:
    limits = _limits()
    start = np.array([[0.0, 0.0, 0.0, 3.0, 0.5]])
    first = np.array([[0.3, 0.0, 0.05, 3.0, 0.5]])
    paths = contingency_paths(start, first, limits)
    tau = paths.t_s[1]
    assert paths.delays_s.tolist() == [0.0, 0.1]
    for p, delay in enumerate(paths.delays_s):
        v = paths.states[0, p, :, V]
        stop = int(paths.stop[0, p])
        assert v[stop] == 0.0 and v[stop - 1] > 0.0 and np.all(v[stop:] == 0.0)
        # At rest after the tick, the delay and 3 m/s / 2 m/s^2 of braking.
        assert paths.t_s[stop] == pytest.approx(0.1 + delay + 1.5, abs=tau)
        braking = -np.diff(v[int(round((0.1 + delay) / tau)) : stop + 1]) / tau
        assert np.allclose(braking, 2.0)


def _hallway(x_m: float, unseen_from_x_m: float | None) -> Observation:
    """A 3 m wide straight hallway, robot at ``x_m`` heading +x at 3 m/s, unseen beyond ``unseen_from_x_m``."""
    rects = ((0.0, 30.0, 0.0, 1.5), (0.0, 30.0, 4.5, 6.0))
    obs = _observation(30.0, rects, (x_m, 3.0))
    xs, _ = obs.grid.cell_centres()
    visible = np.ones_like(obs.visible)
    if unseen_from_x_m is not None:
        visible[:, xs > unseen_from_x_m] = False
    return Observation(**{**obs.__dict__, "visible": visible, "robot": RobotState(x_m, 3.0, 0.0, 3.0)})


def test_check_motion_refuses_full_speed_towards_unseen_space_and_admits_braking() -> None:
    """The governor's call: at 3 m/s with unseen space 3 m ahead neither going on nor braking
    stops in time; with it 6 m ahead braking does, going on does not; 7 m ahead both do."""
    limits = _limits()
    near = _hallway(10.0, 13.0)
    assert not check_motion(near, Command(3.0, 0.0), limits).admissible
    assert not check_motion(near, Command(0.0, 0.0), limits).admissible
    # At rest, standing (or turning on the spot) is admissible whoever may come: contact with a
    # robot at rest is allowed; creeping off is not with someone hidden within reach.
    touching = _hallway(10.0, 10.6)
    at_rest = Observation(**{**touching.__dict__, "robot": RobotState(10.0, 3.0, 0.0, 0.0)})
    assert check_motion(at_rest, Command(0.0, 0.5), limits).admissible
    assert not check_motion(at_rest, Command(0.2, 0.0), limits).admissible
    far = _hallway(10.0, 16.0)
    assert not check_motion(far, Command(3.0, 0.0), limits).admissible
    verdict = check_motion(far, Command(0.0, 0.0), limits)
    assert verdict.admissible and verdict.margin_s > 0.0
    assert verdict.contingency.states[-1, V] == 0.0
    assert check_motion(_hallway(10.0, 17.0), Command(3.0, 0.0), limits).admissible
    assert check_motion(_hallway(10.0, None), Command(3.0, 0.0), limits).admissible


def test_a_contingency_into_a_wall_is_not_admissible() -> None:
    limits = _limits()
    obs = _observation(8.0, FRAME + ((5.0, 8.0, 0.0, 8.0),), (3.0, 4.0))
    fast = Observation(**{**obs.__dict__, "robot": RobotState(3.0, 4.0, 0.0, 2.5)})
    assert not check_motion(fast, Command(2.5, 0.0), limits).admissible  # 2.06 m to stop, 1.7 m to the wall
    slow = Observation(**{**obs.__dict__, "robot": RobotState(3.0, 4.0, 0.0, 1.0)})
    assert check_motion(slow, Command(1.0, 0.0), limits).admissible


@pytest.mark.parametrize("seed", range(5))
def test_the_compiled_dijkstra_gives_scipys_distances(seed: int) -> None:
    rng = np.random.default_rng(seed)
    rows, cols = (int(n) for n in rng.integers(2, 60, size=2))
    passable = rng.random((rows, cols)) > rng.uniform(0.0, 0.5)
    sources = rng.random((rows, cols)) < rng.uniform(0.001, 0.05)
    cap = float(rng.uniform(0.3, 5.0))
    ref = geodesic_distance_reference(passable, sources, 0.0924, 0.1307, cap)
    with kernels.backend("numba"):
        fast = geodesic_distance(passable, sources, 0.0924, 0.1307, cap)
    np.testing.assert_array_equal(np.isinf(fast), np.isinf(ref))
    np.testing.assert_allclose(fast[np.isfinite(ref)], ref[np.isfinite(ref)], rtol=0, atol=1e-12)


def _serpentine(rows: int, cols: int) -> np.ndarray:
    """Passable cells of a maze whose only path turns back up and down the rows: walls on every
    other column, open at the bottom and the top by turns."""
    passable = np.ones((rows, cols), dtype=bool)
    for k, c in enumerate(range(1, cols - 1, 2)):
        passable[:-1, c] = k % 2 == 1  # open at the last row ...
        passable[1:, c] &= k % 2 == 0  # ... or at the first
    return passable


@pytest.mark.skipif(kernels.numba is None, reason="numba is not installed")
@pytest.mark.parametrize("seed", range(3))
def test_the_sweeps_and_the_compiled_dijkstra_give_the_same_distances_bit_for_bit(seed: int) -> None:
    """The fast path's raster sweeps reach Dijkstra's fixed point exactly (the same sums along the
    same paths), also on a maze they cannot settle in ``SWEEP_ROUNDS`` rounds (where the fast path
    hands over to the compiled Dijkstra)."""
    rng = np.random.default_rng(seed)
    passable = _serpentine(30, 41)
    sources = np.zeros_like(passable)
    sources[0, 0] = True
    cap = 1000.0  # the whole maze: its one path turns back 20 times
    sweeps, converged = fast_failsafe._geodesic_sweeps(passable, sources, 0.0924, 0.1307, cap,
                                                       fast_failsafe.SWEEP_ROUNDS)
    assert not converged
    ref = geodesic_distance_reference(passable, sources, 0.0924, 0.1307, cap)
    with kernels.backend("numba"):
        np.testing.assert_array_equal(geodesic_distance(passable, sources, 0.0924, 0.1307, cap), ref)
    np.testing.assert_array_equal(fast_failsafe.geodesic_distance_dijkstra(passable, sources, 0.0924, 0.1307, cap), ref)
    # Random open layouts with many sources, as the field's windows are: settled in a few rounds.
    for _ in range(20):
        rows, cols = (int(n) for n in rng.integers(2, 90, size=2))
        passable = rng.random((rows, cols)) > rng.uniform(0.0, 0.3)
        sources = rng.random((rows, cols)) < rng.uniform(0.001, 0.2)
        cap = float(rng.uniform(0.3, 5.0))
        sweeps, converged = fast_failsafe._geodesic_sweeps(passable, sources, 0.0924, 0.1307, cap, 100)
        assert converged
        np.testing.assert_array_equal(sweeps, fast_failsafe.geodesic_distance_dijkstra(passable, sources, 0.0924, 0.1307, cap))
        np.testing.assert_array_equal(sweeps, geodesic_distance_reference(passable, sources, 0.0924, 0.1307, cap))


@pytest.mark.parametrize("seed", range(3))
def test_the_compiled_speed_bound_is_the_numpy_references(seed: int) -> None:
    """``failsafe_v_bound_mps`` by the compiled loop and by the numpy paths, poses all over a map
    with unseen space, turning and not; several levels found, 0 among them."""
    rng = np.random.default_rng(seed)
    obs = _observation(8.0, FRAME + ((3.0, 3.2, 0.0, 5.0),), (2.0, 4.0))
    xs, ys = obs.grid.cell_centres()
    visible = np.hypot(xs[None, :] - 2.0, ys[:, None] - 4.0) < rng.uniform(2.0, 4.0)
    obs = Observation(**{**obs.__dict__, "visible": visible})
    limits = _limits()
    with kernels.backend("numpy"):
        field = travel_time_field(obs, limits)
    found = set()
    for k in range(40):
        robot = RobotState(float(rng.uniform(0.5, 7.5)), float(rng.uniform(0.5, 7.5)), float(rng.uniform(-3.2, 3.2)),
                           0.0, float(rng.uniform(-1.2, 1.2)) if k % 2 else 0.0)
        answers = []
        for name in ("numpy", "numba"):
            with kernels.backend(name):
                answers.append(speed_bound_mps(field, robot, limits))
        assert answers[0] == answers[1]
        found.add(answers[0])
    assert 0.0 in found and len(found) >= 4


@pytest.mark.parametrize("seed", range(4))
def test_the_compiled_check_and_field_are_the_numpy_references(seed: int) -> None:
    rng = np.random.default_rng(seed)
    rects = FRAME + ((3.0, 3.2, 0.0, float(rng.uniform(2.0, 6.0))), (5.0, 8.0, 6.0, 6.4))
    obs = _observation(8.0, rects, (2.0, 4.0))
    xs, ys = obs.grid.cell_centres()
    visible = np.hypot(xs[None, :] - 2.0, ys[:, None] - 4.0) < rng.uniform(2.0, 4.0)
    tracks = tuple(HumanTrack(i, p, np.zeros(2), p[None, :], 0.1, 0.25) for i, p in enumerate(rng.uniform(1.0, 7.0, (3, 2))))
    obs = Observation(**{**obs.__dict__, "visible": visible, "tracks": tracks})
    limits = _limits()
    starts = np.column_stack([np.full(40, 2.0), np.full(40, 4.0), rng.uniform(-1, 1, 40), rng.uniform(0, 3, 40),
                              rng.uniform(-1, 1, 40)])
    firsts = starts.copy()
    firsts[:, V] = np.clip(starts[:, V] + rng.uniform(-0.2, 0.2, 40), 0.0, 3.0)
    firsts[:, 0] += np.cos(starts[:, 2]) * 0.5 * (starts[:, V] + firsts[:, V]) * 0.1
    firsts[:, 1] += np.sin(starts[:, 2]) * 0.5 * (starts[:, V] + firsts[:, V]) * 0.1
    emerged = np.array([[5.5, 2.0]])
    answers = []
    for name in ("numpy", "numba"):
        with kernels.backend(name):
            field = travel_time_field(obs, limits, emerged)
            paths = contingency_paths(starts, firsts, limits)
            answers.append((field, paths, check_paths(field, paths, MapClearance.of(obs), limits)))
    (f_ref, p_ref, v_ref), (f_fast, p_fast, v_fast) = answers
    np.testing.assert_array_equal(p_ref.stop, p_fast.stop)
    np.testing.assert_allclose(p_ref.states, p_fast.states, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(f_ref.sources, f_fast.sources)
    np.testing.assert_allclose(f_ref.time_s, f_fast.time_s, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(v_ref.first_violation, v_fast.first_violation)
    np.testing.assert_allclose(v_ref.margin_s, v_fast.margin_s, rtol=0, atol=1e-12)
    assert 0 < v_ref.admissible.sum() < 40


@pytest.mark.parametrize("seed", range(3))
def test_the_planners_compiled_test_of_a_tick_is_the_numpy_paths(seed: int) -> None:
    """``Failsafe.assess`` on the fast path (contingencies, verdicts and the speed bound in one
    compiled call) against the numpy paths: the same rows, verdicts, margins and bound."""
    rng = np.random.default_rng(seed)
    rects = FRAME + ((3.0, 3.2, 0.0, float(rng.uniform(2.0, 6.0))),)
    obs = _observation(8.0, rects, (2.0, 4.0))
    xs, ys = obs.grid.cell_centres()
    visible = np.hypot(xs[None, :] - 2.0, ys[:, None] - 4.0) < rng.uniform(2.0, 4.0)
    obs = Observation(**{**obs.__dict__, "visible": visible,
                         "robot": RobotState(2.0, 4.0, float(rng.uniform(-1, 1)), float(rng.uniform(0, 3)), 0.3)})
    params = PlannerParams()
    limits = _limits()
    starts = np.column_stack([np.full(30, 2.0), np.full(30, 4.0), rng.uniform(-1, 1, 30), rng.uniform(0, 3, 30),
                              rng.uniform(-1, 1, 30)])
    firsts = starts.copy()
    firsts[:, V] = np.clip(starts[:, V] + rng.uniform(-0.2, 0.2, 30), 0.0, 3.0)
    firsts[:, 0] += np.cos(starts[:, 2]) * 0.5 * (starts[:, V] + firsts[:, V]) * 0.1
    firsts[:, 1] += np.sin(starts[:, 2]) * 0.5 * (starts[:, V] + firsts[:, V]) * 0.1
    states = np.stack([starts, firsts], axis=1)
    group = np.repeat(np.arange(15), 2)  # two candidates per prefix group
    representative = np.arange(0, 30, 2)
    ticks = []
    for name in ("numpy", "numba"):
        with kernels.backend(name):
            failsafe = Failsafe()
            field = failsafe.field(obs, params, limits)
            ticks.append(failsafe.assess(obs, params, limits, field, states, group, representative))
    ref, fast = ticks
    np.testing.assert_array_equal(ref.paths.stop, fast.paths.stop)
    np.testing.assert_allclose(ref.paths.states, fast.paths.states, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ref.paths.t_s, fast.paths.t_s, rtol=0, atol=0)
    np.testing.assert_array_equal(ref.verdict.first_violation, fast.verdict.first_violation)
    np.testing.assert_array_equal(ref.verdict.admissible, fast.verdict.admissible)
    np.testing.assert_allclose(ref.verdict.margin_s, fast.verdict.margin_s, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(ref.admissible, fast.admissible)
    assert ref.v_bound_mps == fast.v_bound_mps
    assert 0 < ref.verdict.admissible.sum() < 15

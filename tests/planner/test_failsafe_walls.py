"""The fail-safe's wall check (planner.failsafe ``wall_hits``, ``check_paths``) is a lower bound.

Analytic cases: maps whose occupied cells are those with a centre inside an axis-aligned block
or beyond a diagonal wall, cells of 0.05 and 0.1 m, grids whose cell edges do not fall on the
walls. The truth is the exact distance from a point to the union of the occupied cells'
squares, by brute force over every occupied cell; a path's truth is that distance at many
points along it. The check must never admit a row whose disc overlaps an occupied square, and
must admit rows 1 cm clear (it errs by no more than rounding).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from planner.config import PlannerParams
from planner.failsafe import (
    WALL_HOLD_SLACK_M,
    WALL_MARGIN_M,
    Failsafe,
    FailsafeLimits,
    MapClearance,
    check_motion,
    check_paths,
    contingency_paths,
    row_segments,
    travel_time_field,
    wall_hits,
    wall_hits_reference,
)
from planner.fast import base as kernels
from planner.primitives import V
from planner.state import Command, GridSpec, Observation, RobotState
from tests.marks import first_fast

RADIUS = 0.3
#: Cell edges off the walls: the grid's origin is not on any wall's coordinate.
ORIGIN = (-0.013, 0.021)
Wall = Callable[[np.ndarray, np.ndarray], np.ndarray]
#: A block whose face (x = 4) and convex corner (4, 4) face the robot's side.
BLOCK: Wall = lambda x, y: (x > 4.0) & (y > 4.0)  # noqa: E731
#: The half-plane beyond a line through (4, 4) at 35 degrees: a staircase of squares.
NORMAL = np.array([math.cos(math.radians(-55.0)), math.sin(math.radians(-55.0))])
DIAGONAL: Wall = lambda x, y: (x - 4.0) * NORMAL[0] + (y - 4.0) * NORMAL[1] > 0.0  # noqa: E731
WALLS = {"block": BLOCK, "diagonal": DIAGONAL}


def _observation(res: float, wall: Wall, robot: RobotState | None = None) -> Observation:
    """An 8 m square map of cells ``res`` [m] whose occupied cells are those with a centre in
    ``wall``; everything seen (no hidden person anywhere: only the wall check bites)."""
    n = int(round(8.0 / res))
    grid = GridSpec(ORIGIN[0], ORIGIN[1], res, n, n)
    xs, ys = grid.cell_centres()
    occupied = np.asarray(wall(xs[None, :], ys[:, None]))
    return Observation(
        time_s=0.0, robot=robot if robot is not None else RobotState(2.0, 2.0, 0.0), goal_W=None, tracks=(),
        grid=grid, static_occupied=occupied, visible=np.ones((n, n), dtype=bool),
    )


def _true_gap(obs: Observation, xy: np.ndarray) -> np.ndarray:
    """Exact distance from points ``(N, 2)`` to the union of the occupied cells' squares [m]."""
    g = obs.grid
    rows, cols = np.nonzero(obs.static_occupied)
    x0 = g.origin_x_m + cols * g.resolution_m
    y0 = g.origin_y_m + rows * g.resolution_m
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    out = np.empty(len(xy))
    for lo in range(0, len(xy), 256):
        p = xy[lo : lo + 256]
        dx = np.maximum(np.maximum(x0[None, :] - p[:, 0, None], 0.0), p[:, 0, None] - x0[None, :] - g.resolution_m)
        dy = np.maximum(np.maximum(y0[None, :] - p[:, 1, None], 0.0), p[:, 1, None] - y0[None, :] - g.resolution_m)
        out[lo : lo + 256] = np.sqrt(dx * dx + dy * dy).min(axis=1)
    return out


def _points_near(wall: str, rng: np.random.Generator, n: int) -> np.ndarray:
    """``(n, 2)`` points whose distance to the wall's true boundary is within a few cells of the radius."""
    d = rng.uniform(RADIUS - 0.15, RADIUS + 0.15, n)
    if wall == "block":
        face = np.column_stack([4.0 - d[: n // 2], rng.uniform(5.0, 7.0, n // 2)])
        angle = rng.uniform(math.pi, 1.5 * math.pi, n - n // 2)
        corner = 4.0 + d[n // 2 :, None] * np.column_stack([np.cos(angle), np.sin(angle)])
        return np.vstack([face, corner])
    along = rng.uniform(-2.0, 2.0, n)
    tangent = np.array([-NORMAL[1], NORMAL[0]])
    return 4.0 + along[:, None] * tangent[None, :] - d[:, None] * NORMAL[None, :]


def _limits() -> FailsafeLimits:
    return FailsafeLimits.from_params(PlannerParams(), v_max_mps=3.0, robot_radius_m=RADIUS)


@pytest.mark.parametrize("res", [0.05, 0.1])
@pytest.mark.parametrize("wall", list(WALLS))
def test_a_robot_at_rest_is_admitted_exactly_when_its_disc_clears_every_occupied_square(wall: str, res: float) -> None:
    """At rest the contingency is one row: admitted iff the exact gap exceeds the radius (a start
    inside the drift margin ``WALL_MARGIN_M`` may stay where it is: ``wall_radius_m``). The old
    check (the centres' clearance against radius plus half a cell) admitted discs up to
    sqrt(2) - 1/2 cells into a square and refused some 1 cm clear."""
    obs = _observation(res, WALLS[wall])
    limits = _limits()
    rng = np.random.default_rng(int(res * 100) + len(wall))
    xy = _points_near(wall, rng, 600)
    starts = np.column_stack([xy, rng.uniform(-math.pi, math.pi, len(xy)), np.zeros(len(xy)), np.zeros(len(xy))])
    field = travel_time_field(obs, limits)
    paths = contingency_paths(starts, starts, limits)
    assert (paths.stop == 0).all()
    admitted = check_paths(field, paths, MapClearance.of(obs), limits).admissible
    gap = _true_gap(obs, xy)
    assert (gap > RADIUS).any() and (gap < RADIUS).any()  # both sides sampled
    assert ((gap > RADIUS) & (gap <= RADIUS + WALL_MARGIN_M)).any()  # and inside the drift margin
    assert (gap[admitted] > RADIUS).all()  # never admits a disc that overlaps a square
    assert admitted[gap > RADIUS + 1e-9].all()  # in fact exact


@pytest.mark.parametrize("res", first_fast([0.1, 0.05]))
@pytest.mark.parametrize("wall", list(WALLS))
def test_a_swept_segment_is_refused_iff_its_disc_meets_an_occupied_square(wall: str, res: float) -> None:
    """Segments of up to 7.5 cm (3 m/s over a quarter tick) near the wall, swept by the radius:
    refused iff some point of the segment is within the radius of a square (the truth sampled
    at 301 points, so within 0.2 mm of the exact distance)."""
    obs = _observation(res, WALLS[wall])
    clearance = MapClearance.of(obs)
    rng = np.random.default_rng(7 + int(res * 100) + len(wall))
    a = _points_near(wall, rng, 400)
    angle = rng.uniform(-math.pi, math.pi, len(a))
    b = a + rng.uniform(0.0, 0.075, len(a))[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])
    need = np.full(len(a), RADIUS)
    f = np.linspace(0.0, 1.0, 301)
    along = a[:, None, :] + f[None, :, None] * (b - a)[:, None, :]
    truth = _true_gap(obs, along.reshape(-1, 2)).reshape(len(a), -1).min(axis=1)
    for name in ("numpy", "numba"):
        with kernels.backend(name):
            hit = wall_hits(clearance, a, b, need)
        assert (truth[~hit] > RADIUS).all(), name  # never admits a swept disc that meets a square
        assert (~hit[truth >= RADIUS + 0.01]).all(), name  # admits every one 1 cm clear
        assert (~hit[truth >= RADIUS + 3e-4]).all(), name  # in fact exact, but for the sampling
        assert hit.any() and not hit.all()


@pytest.mark.parametrize("res", [0.05, 0.1])
def test_the_compiled_wall_check_is_the_numpy_reference(res: float) -> None:
    rng = np.random.default_rng(11)
    for wall in WALLS:
        obs = _observation(res, WALLS[wall])
        clearance = MapClearance.of(obs)
        a = np.vstack([_points_near(wall, rng, 300), rng.uniform(-0.5, 8.5, (100, 2))])  # some off the map
        angle = rng.uniform(-math.pi, math.pi, len(a))
        b = a + rng.uniform(0.0, 0.1, len(a))[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])
        need = RADIUS + rng.uniform(0.0, 0.02, len(a))
        ref = wall_hits_reference(clearance, a, b, need)
        with kernels.backend("numba"):
            fast = wall_hits(clearance, a, b, need)
        np.testing.assert_array_equal(ref, fast)
        assert ref.any() and not ref.all()


@pytest.mark.parametrize("wall", list(WALLS))
def test_no_admitted_contingency_brings_the_disc_onto_a_square(wall: str) -> None:
    """Random moving starts near the wall (speeds to 3 m/s, turn rates to 1 rad/s): every row
    of every admitted contingency, and 20 points on each segment between rows, keep the disc off
    every occupied square by the drift margin, or, from a start already inside it, no nearer than
    the start (less ``WALL_HOLD_SLACK_M``); both backends agree."""
    obs = _observation(0.05, WALLS[wall])
    limits = _limits()
    clearance = MapClearance.of(obs)
    rng = np.random.default_rng(3 + len(wall))
    n = 120
    xy = _points_near(wall, rng, n) + rng.normal(0.0, 0.05, (n, 2))
    starts = np.column_stack([xy, rng.uniform(-math.pi, math.pi, n), rng.uniform(0.0, 3.0, n), rng.uniform(-1, 1, n)])
    firsts = starts.copy()
    firsts[:, V] = np.clip(starts[:, V] + rng.uniform(-0.3, 0.3, n), 0.0, 3.0)
    firsts[:, 2] += starts[:, 4] * 0.1
    mid = starts[:, 2] + 0.5 * starts[:, 4] * 0.1
    firsts[:, 0] += np.cos(mid) * 0.5 * (starts[:, V] + firsts[:, V]) * 0.1
    firsts[:, 1] += np.sin(mid) * 0.5 * (starts[:, V] + firsts[:, V]) * 0.1
    field = travel_time_field(obs, limits)
    verdicts = []
    for name in ("numpy", "numba"):
        with kernels.backend(name):
            paths = contingency_paths(starts, firsts, limits)
            verdicts.append(check_paths(field, paths, clearance, limits))
    np.testing.assert_array_equal(verdicts[0].first_violation, verdicts[1].first_violation)
    admitted = verdicts[0].admissible
    assert admitted.any() and not admitted.all()
    frm, to, _ = row_segments(paths, RADIUS)
    stop = paths.stop.reshape(-1)
    active = np.arange(paths.t_s.size)[None, :] <= stop[:, None]
    f = np.linspace(0.0, 1.0, 20)
    ok = np.repeat(admitted, paths.stop.shape[1])
    pts = frm[ok][active[ok]][:, None, :] + f[None, :, None] * (to[ok][active[ok]] - frm[ok][active[ok]])[:, None, :]
    start_gap = np.repeat(_true_gap(obs, xy), paths.stop.shape[1])[ok]
    keep = np.minimum(RADIUS + WALL_MARGIN_M, np.maximum(start_gap - WALL_HOLD_SLACK_M, RADIUS))
    row_keep = np.broadcast_to(keep[:, None], active[ok].shape)[active[ok]]
    assert (_true_gap(obs, pts.reshape(-1, 2)).reshape(len(row_keep), -1) > row_keep[:, None]).all()


@pytest.mark.parametrize("res", [0.05, 0.1])
def test_driving_along_a_wall_a_centimetre_clear_is_admitted_and_turning_into_it_is_not(res: float) -> None:
    """At 1 m/s parallel to the block's face with 1 cm between the disc and the face's squares the
    whole contingency keeps that 1 cm: admitted (the old check's half cell and half a row's step
    refused it); heading 5 degrees into the face it is refused."""
    obs = _observation(res, BLOCK)
    face_x = obs.grid.origin_x_m + res * math.ceil((4.0 - obs.grid.origin_x_m) / res - 0.5)  # first occupied column's edge
    x = face_x - RADIUS - 0.01
    limits = _limits()
    along = check_motion(_observation(res, BLOCK, RobotState(x, 5.0, math.pi / 2, 1.0, 0.0)), Command(1.0, 0.0), limits)
    assert math.isclose(float(_true_gap(obs, np.array([[x, 5.0]]))[0]), RADIUS + 0.01, abs_tol=1e-9)
    assert along.admissible
    into = check_motion(
        _observation(res, BLOCK, RobotState(x, 5.0, math.pi / 2 - math.radians(5.0), 1.0, 0.0)), Command(1.0, 0.0), limits
    )
    assert not into.admissible


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_a_robot_left_inside_the_drift_margin_may_stand_or_move_away_but_not_nearer(backend: str) -> None:
    """R6 ``blind-corner`` seed 1303 at 1.0 m/s: a contingency admitted 6 mm clear left the robot
    at rest 3 mm clear of the wall (the drive is not the model), inside ``WALL_MARGIN_M``. Every
    path then failed at its first row, standing still included: the robot ran its contingency,
    at rest, for the last 7.7 s of the episode and ended stuck. Now standing still, driving along
    the wall and turning away pass; turning into it does not, nor does a start 1 cm clear that
    would end inside the margin."""
    res = 0.05
    obs = _observation(res, BLOCK)
    face_x = obs.grid.origin_x_m + res * math.ceil((4.0 - obs.grid.origin_x_m) / res - 0.5)
    x = face_x - RADIUS - 0.003
    assert math.isclose(float(_true_gap(obs, np.array([[x, 5.0]]))[0]), RADIUS + 0.003, abs_tol=1e-9)
    limits = _limits()
    params = PlannerParams()

    def motion(theta: float, v: float, command: Command) -> bool:
        robot_obs = _observation(res, BLOCK, RobotState(x, 5.0, theta, v, 0.0))
        return check_motion(robot_obs, command, limits).admissible

    with kernels.backend(backend):
        assert motion(math.pi / 2, 0.0, Command(0.0, 0.0))  # stand still
        assert motion(math.pi / 2, 0.0, Command(1.0, 0.0))  # along the face
        assert motion(math.pi / 2 + math.radians(20.0), 0.5, Command(0.5, 0.0))  # away from it
        assert not motion(math.pi / 2 - math.radians(5.0), 0.5, Command(0.5, 0.0))  # into it
        # the planner's tick: the same answers through Failsafe.assess (one compiled call)
        robot = RobotState(x, 5.0, math.pi / 2, 0.0, 0.0)
        tick_obs = _observation(res, BLOCK, robot)
        failsafe = Failsafe()
        field = failsafe.field(tick_obs, params, limits)
        start = np.array([x, 5.0, math.pi / 2, 0.0, 0.0])
        stand, into = start.copy(), start.copy()
        into[:2] += np.array([0.01, 0.0])  # one tick 1 cm towards the face
        into[V] = 0.1
        tick = failsafe.assess(tick_obs, params, limits, field, np.stack([np.stack([start, stand]), np.stack([start, into])]),
                               np.arange(2), np.arange(2))
        assert tick.admissible.tolist() == [True, False]
        # outside the band the margin stays: from 1 cm clear, creeping at the face passes while
        # every contingency keeps 5 mm clear (0.03 m/s) and fails once one comes nearer (0.07 m/s)
        clear_obs = _observation(res, BLOCK, RobotState(face_x - RADIUS - 0.01, 5.0, 0.0, 0.0, 0.0))
        assert check_motion(clear_obs, Command(0.03, 0.0), limits).admissible
        assert not check_motion(clear_obs, Command(0.07, 0.0), limits).admissible


@pytest.mark.parametrize("seed", range(3))
def test_the_compiled_wall_check_scans_the_edge_squares_only_and_agrees_with_the_reference(seed: int) -> None:
    """The compiled check looks at the occupied squares with a free side neighbour (and the square
    a row starts in); on clutter (single cells, pillars with holes, thin and thick walls, cells on
    the map's edge) and segments everywhere, in and out of walls, it gives the reference's answers."""
    rng = np.random.default_rng(seed)
    res = 0.05
    n = 120
    occupied = rng.random((n, n)) < 0.01  # single cells
    for _ in range(12):  # blocks of random size, some with holes
        r, c = (int(v) for v in rng.integers(0, n - 10, 2))
        h, w = (int(v) for v in rng.integers(1, 12, 2))
        occupied[r : r + h, c : c + w] = True
        if h > 4 and w > 4 and rng.random() < 0.5:
            occupied[r + 2 : r + h - 2, c + 2 : c + w - 2] = False
    occupied[:, :3] = True  # a wall on the map's edge
    grid = GridSpec(ORIGIN[0], ORIGIN[1], res, n, n)
    obs = Observation(time_s=0.0, robot=RobotState(1.0, 1.0, 0.0), goal_W=None, tracks=(), grid=grid,
                      static_occupied=occupied, visible=np.ones((n, n), dtype=bool))
    clearance = MapClearance.of(obs)
    inner = occupied & ~clearance.edge
    assert inner.any() and clearance.edge.any()
    # An edge cell is occupied with a free (or off-map) side neighbour; every other occupied cell has none.
    padded = np.pad(occupied, 1, constant_values=False)
    sides = padded[:-2, 1:-1] & padded[2:, 1:-1] & padded[1:-1, :-2] & padded[1:-1, 2:]
    np.testing.assert_array_equal(clearance.edge, occupied & ~sides)
    a = rng.uniform(-0.2, n * res + 0.2, (3000, 2))
    angle = rng.uniform(-math.pi, math.pi, len(a))
    b = a + rng.uniform(0.0, 0.1, len(a))[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])
    need = RADIUS * rng.uniform(0.1, 1.2, len(a))
    ref = wall_hits_reference(clearance, a, b, need)
    with kernels.backend("numba"):
        fast = wall_hits(clearance, a, b, need)
    np.testing.assert_array_equal(ref, fast)
    assert 0.1 < ref.mean() < 0.9

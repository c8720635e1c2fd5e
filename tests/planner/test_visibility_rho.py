"""The visibility-aware rho: hidden hypothetical humans cost only until a candidate would see them in time.

Fixed samples (common random numbers): the same Psi paths are scored against
every candidate, so the comparisons below measure the candidates and the
occluders, not sampling noise.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from planner.blind import make_blind_planner
from planner.config import PlannerParams
from planner.critics.visibility_rho import Occluders, RevealRisk, RhoParams, reveal_aware_risk
from planner.footprint import Footprint, WallSegments, blocked_by_walls, extract_wall_segments
from planner.peek_pass import make_nopeek_planner, make_peek_frontier_planner, make_peek_planner
from planner.state import GridSpec, RobotState
from planner.synthetic import Walker, hallway_observation

DT_S = 0.1
T = 30
V_MAX = 3.0


def _straight(y0_m: float, y1_m: float, speed_mps: float, shift_steps: int = 10) -> tuple[np.ndarray, ...]:
    """A candidate from (0, y0) along +x at constant speed that shifts to lane y1 over ``shift_steps``."""
    t = np.arange(1, T + 1)
    x = speed_mps * DT_S * t
    y = y0_m + (y1_m - y0_m) * np.clip(t / shift_steps, 0.0, 1.0)
    xy = np.stack([x, y], axis=-1)
    heading = np.zeros(T)
    return xy, heading, np.full(T, speed_mps)


def _oncoming(start_x_m: float, y_m: float, speed_mps: float) -> np.ndarray:
    """``(T, 2)`` a hypothetical human walking towards -x."""
    t = np.arange(1, T + 1)
    return np.stack([start_x_m - speed_mps * DT_S * t, np.full(T, y_m)], axis=-1)


#: The term's parameters of these cases: contact at 0.30 + 0.25 m, a 0.3 m band, a reaction of
#: 0.3 s and braking at 2 m/s^2, a reveal check every step, the mean over Psi (alpha 1), no tolerance.
RHO = dataclasses.replace(
    RhoParams.of(PlannerParams()), human_radius_m=0.25, psi_band_m=0.3, dt_s=DT_S, reaction_time_s=0.3,
    a_brake_mps2=2.0, reveal_check_steps=1, alpha_peek=1.0, eps_peek=0.0,
    footprint_lidar_range_m=Footprint().lidar_range_m, footprint_camera_range_m=Footprint().camera_range_m,
    footprint_camera_half_fov_rad=Footprint().camera_half_fov_rad,
)


def _risk(cands: list[tuple[np.ndarray, ...]], psi: np.ndarray, occluders: Occluders) -> RevealRisk:
    xy = np.stack([c[0] for c in cands])
    heading = np.stack([c[1] for c in cands])
    speed = np.stack([c[2] for c in cands])
    return reveal_aware_risk(xy, heading, speed, psi, occluders, 0.30, V_MAX, RHO)


def _walker_ahead(radius_m: float = 0.5, speed_mps: float = 2.0) -> Occluders:
    """A walker from (1.5, 0) along +x: it hides the lane y = 0.9 beyond it from a robot behind it."""
    t = np.arange(1, T + 1)
    centre = np.stack([1.5 + speed_mps * DT_S * t, np.zeros(T)], axis=-1)[None]
    return Occluders(centre, np.array([radius_m]), WallSegments.empty())


#: Psi: hidden oncoming humans in the passing lane (y = 0.9) far behind the walker.
PSI = np.stack([_oncoming(x0, 0.9, 1.5) for x0 in (8.0, 9.0, 10.0, 11.0)])


def test_a_candidate_that_reveals_the_hidden_lane_gets_a_lower_rho_than_one_of_equal_length_that_does_not() -> None:
    # Both drive 2 m/s for 3 s behind a walker and end in the passing lane (equal length):
    # the peek edges out at once and sees the lane, the blind pass pulls out only after 1.5 s.
    occluders = _walker_ahead()
    peek = _straight(0.0, 0.9, 2.0, shift_steps=5)
    t = np.arange(1, T + 1)
    blind_y = 0.9 * np.clip((t - 15) / 5, 0.0, 1.0)
    blind = (np.stack([2.0 * DT_S * t, blind_y], axis=-1), np.zeros(T), np.full(T, 2.0))
    risk = _risk([blind, peek], PSI, occluders)
    assert risk.rho[1] < risk.rho[0]
    assert risk.rho[0] > 0.0
    reveal = {(int(c), int(p)): int(r) for c, p, r in zip(risk.pair_candidate, risk.pair_psi, risk.pair_reveal_step, strict=True)}
    for p in range(PSI.shape[0]):
        assert reveal[(1, p)] < reveal[(0, p)]  # the peek saw every hidden human first


def test_the_same_candidate_is_charged_nothing_when_it_sees_the_human_in_time_and_everything_when_blind() -> None:
    # One human in the lane, 9 m ahead, hidden behind a standing walker at 3 m, or not.
    psi = _oncoming(9.0, 0.0, 1.5)[None]
    cand = [_straight(0.0, 0.0, 2.0)]
    open_view = _risk(cand, psi, Occluders(np.zeros((0, T, 2)), np.zeros(0), WallSegments.empty()))
    hidden = _risk(cand, psi, Occluders(np.tile([[3.0, 0.0]], (1, T, 1)), np.array([0.4]), WallSegments.empty()))
    assert open_view.loss[0, 0] == 0.0
    assert np.isclose(hidden.loss[0, 0], (2.0 / V_MAX) ** 2)  # full contact at the candidate's speed


def test_removing_an_occluder_never_increases_rho() -> None:
    rng = np.random.default_rng(7)
    cands = [_straight(0.0, y1, v, shift_steps=s) for y1 in (-0.6, 0.0, 0.6) for v in (1.0, 2.0, 3.0) for s in (5, 15)]
    psi = np.stack([_oncoming(float(x), float(y), float(v)) for x, y, v in zip(
        rng.uniform(5.0, 12.0, 64), rng.uniform(-1.0, 1.0, 64), rng.uniform(0.5, 1.5, 64), strict=True)])
    centres = np.tile(np.array([[3.0, 0.0], [5.0, 0.6], [6.0, -0.7]])[:, None, :], (1, T, 1))
    radii = np.array([0.4, 0.3, 0.3])
    walls = WallSegments(np.array([[4.0, 1.2]]), np.array([[8.0, 1.2]]))
    full = _risk(cands, psi, Occluders(centres, radii, walls))
    for drop in range(3):
        keep = np.arange(3) != drop
        fewer = _risk(cands, psi, Occluders(centres[keep], radii[keep], walls))
        assert np.all(fewer.rho <= full.rho + 1e-12)
        assert np.all(fewer.loss <= full.loss + 1e-12)
    no_wall = _risk(cands, psi, Occluders(centres, radii, WallSegments.empty()))
    assert np.all(no_wall.rho <= full.rho + 1e-12)
    assert full.rho.max() > 0.0  # the occluders do hide something


def test_rho_is_zero_with_no_unseen_free_space_in_reach() -> None:
    # An empty hallway the sensors see end to end (range 60 m): no unknown free cell at all.
    obs = hallway_observation(RobotState(5.0, 0.0, 0.0, 2.0), (), goal_x_m=20.0, length_m=25.0, range_m=60.0)
    planner = make_peek_planner()
    ctx = planner.build_context(obs)
    assert not ctx.local.unknown.any()
    planner.plan(obs)
    assert np.all(planner.last_terms["rho"] == 0.0)


def test_psi_starts_and_walks_in_unseen_free_space_only() -> None:
    obs = hallway_observation(RobotState(5.0, -0.75, 0.0, 1.5), (Walker(6.5, -0.75, 0.3),), goal_x_m=40.0)
    plan = make_peek_planner().plan(obs)
    assert plan.psi_W is not None and plan.psi_W.shape[0] == 256
    row, col = obs.grid.world_to_cell(plan.psi_W)
    assert not np.asarray(obs.static_occupied)[row, col].any()
    # every start (one step before step 1, walking at most 1.5 m/s) lies in unseen space
    start_row, start_col = obs.grid.world_to_cell(plan.psi_W[:, 0])
    assert np.mean(~np.asarray(obs.visible)[start_row, start_col]) > 0.9


def test_peek_uses_the_visibility_aware_rho_and_nopeek_blind_and_peek_frontier_the_frontier_one() -> None:
    from planner.critics.unseen_space import UnseenSpaceCritic
    from planner.critics.visibility_rho import VisibilityRhoCritic

    assert isinstance(make_peek_planner().critics[-1], VisibilityRhoCritic)
    for frontier in (make_nopeek_planner(), make_blind_planner(), make_peek_frontier_planner()):
        assert isinstance(frontier.critics[-1], UnseenSpaceCritic)
    assert make_blind_planner().params.c3 == 0.0


def test_walls_become_merged_segments_that_hide_what_is_behind_them() -> None:
    grid = GridSpec(0.0, 0.0, 0.5, 4, 4)
    occ = np.zeros((4, 4), dtype=bool)
    occ[1:3, 1:3] = True  # a 1 m x 1 m pillar at [0.5, 1.5]^2
    walls = extract_wall_segments(grid, occ)
    assert walls.size == 4
    eye = np.array([[0.1, 1.0], [0.1, 0.1]])
    target = np.array([[1.9, 1.0], [1.9, 0.1]])
    assert blocked_by_walls(eye, target, walls).tolist() == [True, False]


def test_the_critic_reads_a_typed_view_of_its_own_parameters() -> None:
    from planner.critics.visibility_rho import VisibilityRhoCritic

    fields = set(RhoParams.names()) - {"horizon_steps"}  # derived: dt_s and the horizon's length
    assert set(VisibilityRhoCritic.params) <= fields <= set(PlannerParams.model_fields)
    params = PlannerParams().with_changes({"eps_peek": 0.3, "reveal_check_steps": 2, "c3": 50.0})
    view = RhoParams.of(params)
    dumped = {**params.model_dump(), "horizon_steps": params.horizon_steps}
    assert dataclasses.asdict(view) == {name: dumped[name] for name in RhoParams.names()}
    assert view.footprint == Footprint(
        params.footprint_lidar_range_m, params.footprint_camera_range_m, params.footprint_camera_half_fov_rad
    )

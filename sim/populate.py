"""Turn a scenario description into a crowd: placed humans plus a seeded random crowd.

Random humans are drawn uniformly along the hallway near their lane centre
(keep-right lanes for two-way traffic, Helbing & Molnár 1995's lane formation
then holds them there; fixed lanes for the laned trial) and rejected when they
would overlap anyone, the walls, a box or the robot's start. Scenarios with
``group_sizes`` draw groups walking abreast (same speed, side-by-side lanes)
and with ``speed_spread`` a per-group speed spread; placed humans with a
route walk it (``sim.crowd.Crowd`` ``routes``) from their departure time;
oblivious and held humans (``HumanSpec.oblivious``, ``hold_until_within_m``)
keep those flags.
"""

from __future__ import annotations

import numpy as np

from sim.crowd import Crowd, CrowdParams
from sim.jupedsim_crowd import JuPedSimCrowd, check_scenario
from sim.replay import ReplayCrowd
from sim.robot import PROFILES
from sim.scene import HUMAN_RADIUS_M, Scenario, ScenarioError
from sim.world import Hallway

#: Free gap kept between drawn humans [m].
_PLACEMENT_GAP_M = 0.2
#: Free radius kept around the robot's start [m].
_ROBOT_KEEP_OUT_M = 1.2
_MAX_TRIES_PER_HUMAN = 200


def build_crowd(scenario: Scenario, hallway: Hallway, rng: np.random.Generator) -> Crowd:
    """Place the scenario's humans and draw its random crowd.

    A scenario that replays a recording (``Scenario.replay``) gets that
    recording's people instead (``sim.replay.ReplayCrowd``).

    Raises:
        ScenarioError: naming ``density`` (or ``humans``) when the crowd does not fit.
    """
    if scenario.replay is not None:
        replay = scenario.replay
        return ReplayCrowd(hallway, replay.tracks, replay.offset_m, replay.start_s)
    xs: list[float] = []
    ys: list[float] = []
    dirs: list[float] = []
    speeds: list[float] = []
    lanes: list[float] = []
    routes: list[np.ndarray | None] = []
    departs: list[float] = []
    oblivious: list[bool] = []
    holds: list[float] = []
    hold_from: list[tuple[float, float]] = []
    for h in scenario.placed:
        start = h.route[0] if h.route else (h.x_m, h.y_m)
        oblivious.append(h.oblivious)
        holds.append(np.nan if h.hold_until_within_m is None else float(h.hold_until_within_m))
        hold_from.append(start if h.hold_from_xy is None else h.hold_from_xy)
        routes.append(np.asarray(h.route, dtype=float) if h.route else None)
        departs.append(h.depart_s if h.route else 0.0)
        xs.append(h.route[0][0] if h.route else h.x_m)
        ys.append(h.route[0][1] if h.route else h.y_m)
        dirs.append(h.direction)
        speeds.append(h.speed_mps)
        lanes.append(h.lane_y_m)
    r = HUMAN_RADIUS_M
    half = hallway.half_width_m
    spread = max(half - r - 0.02, 0.0)
    robot_xy = np.array(scenario.robot_start[:2])
    robot_r = PROFILES[scenario.profile].radius_m
    leads = [h.x_m for h in scenario.placed if h.role == "lead"]
    lead_x = leads[0] if leads else float(robot_xy[0])
    if scenario.group_sizes or scenario.speed_spread > 0:
        _draw_groups(scenario, hallway, rng, xs, ys, dirs, speeds, lanes, robot_xy, robot_r, lead_x)
        routes += [None] * (len(xs) - len(routes))
        departs += [0.0] * (len(xs) - len(departs))
    for k in range(scenario.crowd_humans if not (scenario.group_sizes or scenario.speed_spread > 0) else 0):
        if scenario.lanes_y_m:
            lane_idx = int(rng.integers(len(scenario.lanes_y_m)))
            lane = scenario.lanes_y_m[lane_idx]
            direction = 1.0
            speed = scenario.human_speed_mps * scenario.lane_speed_factors[lane_idx]
        else:
            direction = 1.0 if k % 2 == 0 else -1.0
            lane = float(np.clip(-direction * 0.25 * hallway.width_m, -spread, spread))
            speed = scenario.human_speed_mps
        for _ in range(_MAX_TRIES_PER_HUMAN):
            x = float(rng.uniform(r, hallway.length_m - r))
            y = float(np.clip(lane + rng.normal(0.0, 0.25), -spread, spread))
            if _fits(x, y, xs, ys, robot_xy, robot_r, hallway, lead_x):
                break
        else:
            which = "density" if scenario.crowd_humans == round(scenario.density * scenario.length_m / 10) else "humans"
            raise ScenarioError(
                f"{which} too high: could not place {scenario.crowd_humans} humans in a "
                f"{hallway.length_m:g} m x {hallway.width_m:g} m hallway"
            )
        xs.append(x)
        ys.append(y)
        dirs.append(direction)
        speeds.append(speed)
        lanes.append(lane)
        routes.append(None)
        departs.append(0.0)
    n = len(xs)
    extra = n - len(oblivious)
    oblivious += [False] * extra
    holds += [np.nan] * extra
    hold_from += list(zip(xs[len(hold_from):], ys[len(hold_from):], strict=True))
    params = CrowdParams(
        lane_gain_per_m=scenario.lane_gain_per_m,
        robot_by_sight=scenario.robot_by_sight,
        rear_walkers=scenario.rear_walkers,
        speed_limit_mps=scenario.walker_speed_limit_mps,
    )
    model = Crowd
    if scenario.crowd_model == "jupedsim":
        check_scenario(scenario)  # no held or oblivious walkers: JuPedSim does not model them
        model = JuPedSimCrowd
    return model(
        hallway,
        positions_W=np.column_stack([xs, ys]) if n else np.zeros((0, 2)),
        directions=np.array(dirs),
        desired_speeds_mps=np.array(speeds),
        lane_y_m=np.array(lanes),
        radii_m=np.full(n, r),
        rng=rng,
        params=params,
        routes=routes if any(r is not None for r in routes) else None,
        depart_s=np.array(departs) if n else None,
        oblivious=np.array(oblivious, dtype=bool) if any(oblivious) else None,
        hold_m=np.array(holds) if np.isfinite(holds).any() else None,
        hold_from_W=np.array(hold_from, dtype=float).reshape(n, 2) if n else None,
    )


def _draw_groups(
    scenario: Scenario,
    hallway: Hallway,
    rng: np.random.Generator,
    xs: list[float],
    ys: list[float],
    dirs: list[float],
    speeds: list[float],
    lanes: list[float],
    robot_xy: np.ndarray,
    robot_r: float,
    lead_x: float,
) -> None:
    """Draw the random crowd as groups walking abreast, with a per-group speed spread (appends)."""
    r = HUMAN_RADIUS_M
    spread = max(hallway.half_width_m - r - 0.02, 0.0)
    sizes = scenario.group_sizes or (1,)
    left = scenario.crowd_humans
    k = 0
    while left > 0:
        size = min(int(rng.choice(sizes)), left)
        direction = 1.0 if k % 2 == 0 else -1.0
        lane = float(np.clip(-direction * 0.25 * hallway.width_m, -spread, spread))
        factor = max(0.2, 1.0 + scenario.speed_spread * float(rng.normal()))
        offsets = (np.arange(size) - 0.5 * (size - 1)) * 0.6
        for _ in range(_MAX_TRIES_PER_HUMAN):
            x = float(rng.uniform(r, hallway.length_m - r))
            centre = float(np.clip(lane + rng.normal(0.0, 0.15), -spread + offsets[-1], spread - offsets[-1]))
            members = [(x, centre + float(o)) for o in offsets]
            ok = True
            for mx, my in members:
                if not _fits(mx, my, xs, ys, robot_xy, robot_r, hallway, lead_x):
                    ok = False
                    break
            if ok:
                break
        else:
            raise ScenarioError(
                f"density too high: could not place {scenario.crowd_humans} humans in a "
                f"{hallway.length_m:g} m x {hallway.width_m:g} m hallway"
            )
        for mx, my in members:
            xs.append(mx)
            ys.append(my)
            dirs.append(direction)
            speeds.append(scenario.human_speed_mps * factor)
            lanes.append(my)
        left -= size
        k += 1


def _fits(
    x: float,
    y: float,
    xs: list[float],
    ys: list[float],
    robot_xy: np.ndarray,
    robot_r: float,
    hallway: Hallway,
    lead_x: float,
) -> bool:
    r = HUMAN_RADIUS_M
    if xs:
        d = np.hypot(np.asarray(xs) - x, np.asarray(ys) - y)
        if np.any(d < 2 * r + _PLACEMENT_GAP_M):
            return False
    if np.hypot(robot_xy[0] - x, robot_xy[1] - y) < max(_ROBOT_KEEP_OUT_M, robot_r + r + _PLACEMENT_GAP_M):
        return False
    # Keep the lane between the robot and the walker ahead of it clear.
    if robot_xy[0] <= x <= lead_x + 0.6 and abs(y - robot_xy[1]) < 0.8:
        return False
    return bool(hallway.is_free(np.array([[x, y]]), r)[0])

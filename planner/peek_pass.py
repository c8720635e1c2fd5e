"""The peek-and-pass planner: motion-primitive search under J = goal + collision + unseen risk.

Sharma & How, "Look Before You Leap: Socially Acceptable High-Speed Ground
Robot Navigation in Crowded Hallways" (§IV). Every tick:

1. search: roll the primitive tree out from the robot state (planner.primitives),
   build the local costmap, visibility and frontier (planner.mapping), sample
   each tracked human's future (planner.prediction) and the hypothetical humans
   Psi on the frontier (planner.risk), all into one ``TickContext``;
2. sum the critics (planner.critics, one module per term):
   ``J = c1 goal + c_heading heading + c2 p_coll^0 + c2 sum_i p_coll^i
   + c_contact p_contact + c3 rho``, where ``p_coll^i`` is a CVaR over human i's
   samples and ``rho = max(0, CVaR_alpha_peek(Psi) - eps_peek)``;
3. pick: execute the first step of the cheapest feasible candidate (receding horizon);
4. label the chosen plan (planner.labels).

The paper's J has three terms; the heading and contact critics, and the
modifiers inside the goal, human and rho critics, are departures documented
in docs/PLANNER.md and in each critic's module. Peeking is not programmed: a
slow sideways move is cheap under rho and reveals the space a walker hides,
after which passing is cheap too.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from planner.config import NOPEEK_C3, PlannerParams
from planner.critics import CRITICS, NOPEEK_CRITICS, Critic, TickContext
from planner.critics.observed_humans import observed_human_risk
from planner.failsafe import Failsafe, FailsafeLimits, FailsafeTick
from planner.fast import base as kernels
from planner.fast import closest_approach as fast_closest_approach
from planner.fast import failsafe as fast_failsafe
from planner.fast import mapping as fast_mapping
from planner.fast.critics.visibility_rho import reveal as fast_reveal_risk
from planner.footprint import WallSegmentCache
from planner.labels import ManeuverLabeler
from planner.mapping import (
    LocalMap,
    StaticClearance,
    build_costmap,
    build_local_map,
    static_collision_prob,
    window_around,
)
from planner.prediction.base import PredictionRequest, Predictor
from planner.prediction.cv import ConstantVelocityPredictor
from planner.prediction.factory import make_predictor
from planner.prediction.rear_yield import apply_rear_yield, not_yielding
from planner.primitives import (
    OMEGA,
    Limits,
    PrimitiveLibrary,
    SharedPrefix,
    V,
    build_library,
    rollout,
)
from planner.risk import sample_hypothetical_humans
from planner.route_frame import rear_tracks, route_tangent
from planner.stage_clock import StageClock
from planner.state import (
    Command,
    FailsafeView,
    GridSpec,
    Maneuver,
    Observation,
    PlanResult,
    RobotState,
    ScoredCandidate,
)
from planner.synthetic import Walker, hallway_observation

log = logging.getLogger(__name__)

#: Candidates returned for display, best first.
TOP_CANDIDATES = 20
#: History handed to the predictor per human [s]: the 8 positions at 0.4 s (2.8 s) that the
#: ETH/UCY-trained predictors (sgan, resmix) look at. CVM-S reads only the last two rows.
HISTORY_S = 2.8


def _histories(obs: Observation, dt_s: float) -> np.ndarray:
    """``(H, K, 2)`` histories at spacing ``dt_s``, oldest first, extrapolated back with the
    track's velocity where the observed history is shorter."""
    steps = int(round(HISTORY_S / dt_s)) + 1
    out = np.empty((len(obs.tracks), steps, 2))
    t_dst = -dt_s * np.arange(steps - 1, -1, -1)
    for i, track in enumerate(obs.tracks):
        hist = np.asarray(track.history_W, dtype=float).reshape(-1, 2)
        pos = np.asarray(track.position_W, dtype=float)
        vel = np.asarray(track.velocity_W, dtype=float)
        if hist.shape[0] < 2 or not track.history_dt_s > 0:
            out[i] = pos[None, :] + vel[None, :] * t_dst[:, None]
            continue
        t_src = -track.history_dt_s * np.arange(hist.shape[0] - 1, -1, -1)
        for axis in range(2):
            out[i, :, axis] = np.interp(t_dst, t_src, hist[:, axis])
        older = t_dst < t_src[0]
        out[i, older] = hist[0][None, :] + vel[None, :] * (t_dst[older] - t_src[0])[:, None]
    return out


def _last_two_rows(obs: Observation, dt_s: float) -> np.ndarray:
    """``(H, 2, 2)``: ``_histories(obs, dt_s)[:, -2:]``, the rows the cv predictor reads, the same values.

    A track sampled at ``dt_s`` with two or more rows gives its own last two rows
    (``np.interp`` at a sample time returns that sample); any other track is
    interpolated as ``_histories`` does.
    """
    out = np.empty((len(obs.tracks), 2, 2))
    for i, track in enumerate(obs.tracks):
        hist = np.asarray(track.history_W, dtype=float).reshape(-1, 2)
        if hist.shape[0] >= 2 and track.history_dt_s == dt_s:
            out[i] = hist[-2:]
        else:
            single = dataclasses.replace(obs, tracks=(track,))
            out[i] = _histories(single, dt_s)[0, -2:]
    return out


def _cv_predictor(params: PlannerParams) -> ConstantVelocityPredictor:
    """The cv predictor with the parameters' noise caps (also the stand-in for a failing one)."""
    return ConstantVelocityPredictor(
        lateral_sigma_cap_mps=params.cv_lateral_sigma_cap_mps, speed_sigma_cap_mps=params.cv_speed_sigma_cap_mps
    )


def _rear_yield(samples_W: np.ndarray, obs: Observation, dt_s: float, brake_mps2: float) -> np.ndarray:
    """``samples_W`` with the humans closing in from behind yielding (``planner.prediction.rear_yield``),
    except those who are due to have adjusted and have not."""
    robot = obs.robot
    velocity = robot.v_mps * np.array([np.cos(robot.theta_rad), np.sin(robot.theta_rad)])
    tangent = route_tangent(obs)
    robot_xy = np.asarray(robot.position_W, dtype=float)
    skip = not_yielding(_histories(obs, dt_s), dt_s, robot_xy, velocity, tangent, obs.robot_radius_m)
    return apply_rear_yield(
        samples_W,
        np.array([t.position_W for t in obs.tracks], dtype=float),
        np.array([t.velocity_W for t in obs.tracks], dtype=float),
        np.asarray(robot.position_W, dtype=float),
        velocity,
        route_tangent(obs),
        obs.robot_radius_m,
        dt_s,
        robot_brake_mps2=brake_mps2,
        skip=skip,
    )


def _local_goal(here_W: np.ndarray, goal_W: np.ndarray, pull_m: float) -> np.ndarray:
    """``(2,)`` the goal pulled to at most ``pull_m`` from ``here_W`` [m]."""
    to_goal = goal_W - here_W
    dist = float(np.linalg.norm(to_goal))
    return np.asarray(here_W + to_goal * min(1.0, pull_m / max(dist, 1e-9)), dtype=float)


_tick_warm = False


def _warm_up_tick() -> None:
    """Plan one tick of a small synthetic scene with each critic set, once per process.

    The compiled loops of the tick (``planner.fast``) compile, or load from
    numba's cache, on first use: seconds on a fresh install. Doing it here
    moves that out of the control loop's first tick into construction.
    """
    global _tick_warm
    if _tick_warm:
        return
    _tick_warm = True
    fast_failsafe.warm_up()
    kernels.warm_up(fast_closest_approach.warm_up, fast_reveal_risk.warm_up)
    walkers = (Walker(12.0, -0.75, 0.5, 0.0), Walker(15.0, 0.75, -1.0, 0.0))
    obs = hallway_observation(RobotState(10.0, -0.75, 0.0, 2.0), walkers, goal_x_m=48.0, track_hidden=True)
    for critics in (CRITICS, NOPEEK_CRITICS):
        PeekPassPlanner(critics=critics).plan(obs)
    kernels.warm_up(fast_mapping.warm_up)  # the synthetic scene has no laser hits: the map's hit filter


def _tick_seed(params: PlannerParams, obs: Observation) -> int:
    """Deterministic per-tick seed: same observation and parameters, same samples."""
    return int(params.seed * 1_000_003 + int(round(obs.time_s * 1000.0))) % (2**32)


class PeekPassPlanner:
    """The paper's planner (``peek``), or its peek-off variant with c3 high (``nopeek``).

    Args:
        params: planner parameters (defaults: ``PlannerParams()``).
        name: registry name reported by the planner.
        critics: the cost terms summed, in order (default: every critic of ``planner.critics.CRITICS``).

    Attributes:
        name: planner name.
        critics: the cost terms this planner sums.
        predictor_name: predictor that produced the last prediction.
    """

    def __init__(
        self, params: PlannerParams | None = None, name: str = "peek", critics: Sequence[Critic] = CRITICS
    ) -> None:
        _warm_up_tick()
        self.name = name
        self.critics = tuple(critics)
        names = [c.name for c in self.critics]
        if not names or len(set(names)) != len(names) or "total" in names:
            raise ValueError(f"critics need distinct names other than 'total', got {names}")
        self._params = params if params is not None else PlannerParams()
        self._predictors: dict[tuple[Any, ...], Predictor] = {}
        self._library_key: tuple[Any, ...] | None = None
        self._library: PrimitiveLibrary | None = None
        # Subtrees of ``_library`` the guard scores, by rows: each keeps its shared prefix.
        self._subsets: dict[bytes, PrimitiveLibrary] = {}
        # Shared-prefix structures of free rows, by library (held, so its id stays its own) (``_prefix_of``).
        self._prefixes: dict[int, tuple[PrimitiveLibrary, dict[bytes, SharedPrefix]]] = {}
        # The last cv prediction: (observation, parameters, seed, samples). A guard refusal of the
        # ``distilled`` planner plans the same observation again, with the same seed.
        self._last_cv: tuple[Observation, PlannerParams, int, np.ndarray] | None = None
        self._labeler = ManeuverLabeler()
        self._clearance = StaticClearance()
        self._walls = WallSegmentCache()
        #: The fail-safe's memory: humans just seen, the map's clearance, the stored contingency.
        self.failsafe = Failsafe()
        self.predictor_name = ""
        #: Drop the predicted samples of tracks behind the robot along the route (the
        #: ``panic_dodges`` counterfactual of ``experiments.panic``); the tracks still
        #: explain their laser hits in the map. Off by default.
        self.drop_rear_samples = False
        #: Weighted cost terms of every candidate of the last scored tick, name -> ``(N,)``.
        self.last_terms: dict[str, np.ndarray] = {}
        #: CPU time of each stage of the last tick [ms] (rollouts, map, visibility, prediction,
        #: psi, one entry per critic, selection), for ``peekpass bench planner``.
        self.last_stage_ms: dict[str, float] = {}

    # -- parameters ------------------------------------------------------------
    @property
    def params(self) -> PlannerParams:
        """The parameters the next ``plan`` uses."""
        return self._params

    def set_params(self, params: PlannerParams) -> None:
        """Swap in ``params`` (already validated, e.g. by ``PlannerParams.with_changes``) for the next ``plan``.

        A newly chosen predictor is built here, before the swap, so that loading
        it (torch and weights for ``sgan``) does not stall a control tick.

        Raises: whatever building the predictor raises; the old parameters stay.
        """
        self._get_predictor(params)
        self._params = params

    def reset(self) -> None:
        """Forget per-episode memory (label history, the fail-safe's memory and stored contingency)."""
        self._labeler.reset()
        self.failsafe.reset()

    # -- the tick ----------------------------------------------------------------
    def plan(self, obs: Observation) -> PlanResult:
        """One tick; never raises (failures stop the robot and say why)."""
        return self.plan_with(obs, self._params)

    def plan_with(self, obs: Observation, params: PlannerParams) -> PlanResult:
        """One tick with ``params`` instead of ``self.params``, which stay as they are (the live
        loop's smaller soft search on a busy machine, ``app.runtime.soft_search``); never raises."""
        start = time.perf_counter()
        try:
            result = self._plan(obs, params)
        except Exception as exc:  # the control loop must never see an exception
            log.exception("peek-pass planner failed")
            result = PlanResult.stopped(f"planner error: {type(exc).__name__}: {exc}")
        elapsed = (time.perf_counter() - start) * 1000.0
        return _with_time(result, elapsed)

    def _get_predictor(self, params: PlannerParams) -> Predictor:
        """``params.predictor``, built once (cv with the noise caps)."""
        name = params.predictor
        key = (name, params.cv_lateral_sigma_cap_mps, params.cv_speed_sigma_cap_mps) if name == "cv" else (name,)
        predictor = self._predictors.get(key)
        if predictor is None:
            predictor = _cv_predictor(params) if name == "cv" else make_predictor(name)
            self._predictors[key] = predictor
        return predictor

    def _get_library(self, params: PlannerParams, limits: Limits) -> PrimitiveLibrary:
        key = (params, limits)
        if self._library is None or self._library_key != key:
            self._library = build_library(params, limits)
            self._library_key = key
            self._subsets = {}
        return self._library

    def _get_subset(self, library: PrimitiveLibrary, rows: np.ndarray) -> PrimitiveLibrary:
        """``library.subset(rows)``, kept while ``library`` is the planner's current one (so its
        shared prefix is found once, not every tick)."""
        if library is not self._library:
            return library.subset(rows)
        key = np.asarray(rows, dtype=np.int64).tobytes()
        subset = self._subsets.get(key)
        if subset is None:
            if len(self._subsets) > 256:
                self._subsets.clear()
            subset = self._subsets[key] = library.subset(rows)
        return subset

    def _prefix_of(self, library: PrimitiveLibrary, free: np.ndarray) -> SharedPrefix:
        """``library.shared_prefix.subset(free)``, kept per library and ``free`` rows (a guarded subtree
        has the same free rows tick after tick): the same structure, found once."""
        held = self._prefixes.get(id(library))
        if held is None or held[0] is not library:
            if len(self._prefixes) > 64:
                self._prefixes.clear()
            held = self._prefixes[id(library)] = (library, {})
        by_rows = held[1]
        key = np.asarray(free, dtype=np.int64).tobytes()
        prefix = by_rows.get(key)
        if prefix is None:
            if len(by_rows) > 256:
                by_rows.clear()
            prefix = by_rows[key] = library.shared_prefix.subset(free)
        return prefix

    def _predict(self, obs: Observation, params: PlannerParams, seed: int) -> tuple[np.ndarray, str]:
        """Samples ``(H, S, T, 2)`` and a fallback reason ('' when the chosen predictor ran).

        On the fast path the cv predictor runs compiled from the histories' last two rows
        (``ConstantVelocityPredictor.predict_compiled``): the same values as ``predict``; the
        samples of the last observation planned are kept (read-only) and served again for that
        very observation object, parameters and seed (the ``distilled`` guard's fallback).
        """
        predictor = self._get_predictor(params)
        if type(predictor) is ConstantVelocityPredictor and kernels.compiled():
            last = self._last_cv
            if last is not None and last[0] is obs and last[1] is params and last[2] == seed:
                self.predictor_name = predictor.name
                return last[3], ""
            rows = _last_two_rows(obs, params.dt_s)
            samples = predictor.predict_compiled(
                rows[:, 1], rows[:, 0], params.dt_s, params.prediction_samples, params.horizon_steps, seed
            )
            if not np.all(np.isfinite(samples)):
                raise ValueError(f"prediction shaped {samples.shape} or not finite")
            samples.flags.writeable = False  # shared with a second plan of the same tick
            self._last_cv = (obs, params, seed, samples)
            self.predictor_name = predictor.name
            return samples, ""
        request = PredictionRequest(
            histories_W=_histories(obs, params.dt_s),
            dt_s=params.dt_s,
            horizon_steps=params.horizon_steps,
            samples=params.prediction_samples,
            seed=seed,
        )
        reason = ""
        try:
            prediction = predictor.predict(request)
            samples = np.asarray(prediction.samples_W, dtype=float)
            expected = (len(obs.tracks), params.prediction_samples, params.horizon_steps, 2)
            if samples.shape != expected or not np.all(np.isfinite(samples)):
                raise ValueError(f"prediction shaped {samples.shape} (want {expected}) or not finite")
            reason = prediction.fallback_reason
            self.predictor_name = prediction.predictor
        except Exception as exc:
            if isinstance(predictor, ConstantVelocityPredictor):
                raise
            reason = f"{predictor.name} predictor failed ({type(exc).__name__}: {exc}); using cv"
            log.warning("predictor fallback: %s", reason)
            prediction = _cv_predictor(params).predict(request)
            samples = prediction.samples_W
            self.predictor_name = prediction.predictor
        return samples, reason

    def _plan(self, obs: Observation, params: PlannerParams) -> PlanResult:
        robot = obs.robot
        state = np.array([robot.x_m, robot.y_m, robot.theta_rad, robot.v_mps, robot.omega_radps])
        if not np.all(np.isfinite(state)):
            return PlanResult.stopped("robot state is not finite")
        if obs.goal_W is None:
            return PlanResult.stopped("no goal")
        goal = np.asarray(obs.goal_W, dtype=float)
        if goal.shape != (2,) or not np.all(np.isfinite(goal)):
            return PlanResult.stopped("goal is not a finite (2,) point")

        clock = StageClock()
        ctx = self.build_context(obs, params, clock)
        # The hypothetical humans each critic scores, sampled here so the profile shows them apart.
        for critic in self.critics:
            critic.psi_W(ctx)
        clock.lap("psi")
        # The cost: every critic's weighted term, summed in order.
        terms: dict[str, np.ndarray] = {}
        for critic in self.critics:
            terms[critic.name] = critic.score(ctx)
            clock.lap(f"critic:{critic.name}")
        total = sum(terms.values(), np.zeros(ctx.size))
        self.last_terms = {**terms, "total": total}
        result = self._pick(obs, ctx, terms, total)
        clock.lap("selection")
        self.last_stage_ms = clock.ms
        return result

    def build_context(
        self,
        obs: Observation,
        params: PlannerParams | None = None,
        clock: StageClock | None = None,
        rows: np.ndarray | None = None,
        guard_approximations: bool = False,
    ) -> TickContext:
        """What the critics score this tick: roll out the candidates, map, predict, sample Psi.

        Args:
            obs: an observation with a finite robot state and goal (``plan`` checks both first).
            params: the parameters of the tick (default: ``self.params``).
            clock: charged with the time of each stage (None: not timed).
            rows: only these candidates of the primitive library, in this order (default: all);
                the map window then covers just them (the ``distilled`` planner's guard).
            guard_approximations: the critics take the guard's compiled paths
                (``TickContext.guard_approximations``).

        Raises:
            ValueError: the observation has no goal.
        """
        params = params if params is not None else self._params
        clock = clock if clock is not None else StageClock()
        if obs.goal_W is None:
            raise ValueError("the observation has no goal")
        goal = np.asarray(obs.goal_W, dtype=float)
        robot = obs.robot
        v_max = min(params.v_max_mps or np.inf, obs.v_max_mps)
        limits = Limits.from_params(params, float(v_max))
        library = self._get_library(params, limits)
        if rows is not None:
            library = self._get_subset(library, rows)
        states = rollout(library, robot, limits, params.horizon_steps)
        clock.lap("rollouts")

        # Hypothetical humans that matter start within reach of a candidate before the
        # time discount has faded their conflicts (two time constants).
        margin = params.human_top_speed_mps * min(params.horizon_s, 2.0 * params.psi_time_constant_s)
        margin = max(margin, params.inflation_m + obs.robot_radius_m) + params.costmap_resolution_m
        bounds = window_around(states[:, :, :2], margin)
        res_m, infl_m, peak = params.costmap_resolution_m, params.inflation_m, params.inflation_peak
        costmap = build_costmap(obs, bounds, res_m, infl_m, peak, static_clearance=self._clearance)
        clock.lap("map")
        # The guard's critics read no frontier (only the frontier Psi of NOPEEK_CRITICS does).
        frontier = not guard_approximations or any(critic.uses_frontier_psi for critic in self.critics)
        local = build_local_map(
            obs, bounds, res_m, infl_m, peak, static_clearance=self._clearance, costmap=costmap, frontier=frontier
        )
        clock.lap("visibility")
        p_static = static_collision_prob(local, states[:, 1:, :2])
        clock.lap("static")
        clear = p_static < 1.0
        failsafe: FailsafeTick | None = None
        if params.failsafe:
            # Every candidate must keep a way to stop ahead of anyone hidden (planner.failsafe).
            fs_limits = FailsafeLimits.from_params(params, float(v_max), obs.robot_radius_m, obs.brake_mps2)
            field = self.failsafe.field(obs, params, fs_limits)
            field_ms = clock.lap_ms("failsafe_field")
            prefix_all = library.shared_prefix
            failsafe = self.failsafe.assess(
                obs, params, fs_limits, field, states, prefix_all.group, prefix_all.representative, field_ms
            )
            clear &= failsafe.admissible
            clock.lap("failsafe_check")
        # Rollouts that hit a wall (or fail the fail-safe) are out whatever else they do: the risk
        # terms score the rest only.
        free = np.flatnonzero(clear)

        seed = _tick_seed(params, obs)
        samples, fallback = self._predict(obs, params, seed)
        tracks = obs.tracks
        if params.rear_model == "yield" and tracks:
            samples = _rear_yield(samples, obs, params.dt_s, params.a_brake_mps2)
        clock.lap("prediction")
        if self.drop_rear_samples and tracks:
            keep = ~rear_tracks(obs)
            samples = samples[keep]
            tracks = tuple(t for t, k in zip(tracks, keep, strict=True) if k)
        static_occupied = np.asarray(obs.static_occupied, dtype=bool)
        wall_layers = ((local.grid, local.occupied), (obs.grid, static_occupied))
        g = local.grid
        walls = self._walls.get(obs.grid, static_occupied).within(
            (g.origin_x_m, g.origin_x_m + g.cols * g.resolution_m, g.origin_y_m, g.origin_y_m + g.rows * g.resolution_m)
        )
        clock.lap("walls")
        psi = np.zeros((0, params.horizon_steps, 2))
        if any(critic.uses_frontier_psi for critic in self.critics):
            psi = self._frontier_psi(local, params, seed, wall_layers)
        clock.lap("psi")
        return TickContext(
            params=params,
            states=states,
            local_goal_W=_local_goal(robot.position_W, goal, params.local_goal_m),
            v_max_mps=float(v_max),
            robot_radius_m=obs.robot_radius_m,
            tracks=tracks,
            local=local,
            p_static=p_static,
            free=free,
            prefix=self._prefix_of(library, free),
            samples_W=samples,
            psi_W=psi,
            prediction_fallback=fallback,
            seed=seed,
            walls=walls,
            guard_approximations=guard_approximations,
            failsafe=failsafe,
        )

    @staticmethod
    def _frontier_psi(
        local: LocalMap, params: PlannerParams, seed: int, wall_layers: tuple[tuple[GridSpec, np.ndarray], ...]
    ) -> np.ndarray:
        """The frontier-only Psi (the ``nopeek`` arm's rho)."""
        return sample_hypothetical_humans(
            local.frontier_W,
            local.frontier_normal_W,
            params.psi_samples,
            params.human_top_speed_mps,
            params.psi_min_speed_fraction,
            params.psi_spread_rad,
            params.horizon_steps,
            params.dt_s,
            params.costmap_resolution_m,
            np.random.default_rng([seed, 1]),
            walls=wall_layers,
        )

    def _pick(self, obs: Observation, ctx: TickContext, terms: dict[str, np.ndarray], total: np.ndarray) -> PlanResult:
        """The cheapest feasible candidate's first step, its label and the best candidates."""
        params, states, samples = ctx.params, ctx.states, ctx.samples_W
        # The hypothetical humans shown are those the rho critic scored.
        psi = next((p for p in (c.psi_W(ctx) for c in self.critics) if p is not None), ctx.psi_W)
        fallback = ctx.prediction_fallback
        feasible = ctx.feasible(total)
        extras: dict[str, float] = {
            "n_candidates": float(ctx.size),
            "n_feasible": float(feasible.sum()),
            "n_psi": float(psi.shape[0]),
            "failed_peek": 0.0,
            "predictor_fallback": 1.0 if fallback else 0.0,
        }
        if ctx.failsafe is not None:
            extras.update(_failsafe_extras(ctx.failsafe))
        if not feasible.any():
            if ctx.failsafe is not None:
                return self._run_contingency(obs, ctx.failsafe, samples, psi, extras)
            result = PlanResult.stopped("no feasible candidate (every rollout hits a static obstacle)")
            return dataclasses.replace(result, predicted_W=samples, psi_W=psi, extras=extras)

        masked = np.where(feasible, total, np.inf)
        order = np.argsort(masked, kind="stable")[: min(TOP_CANDIDATES, int(feasible.sum()))]
        best = int(order[0])

        # Every term of the shown candidates in one gather: ``tolist`` gives ``float(term[k])``'s values.
        names = tuple(terms)
        table = np.stack([np.asarray(terms[name], dtype=float)[order] for name in names], axis=1).tolist() if names else [[] for _ in order]
        candidates = tuple(
            ScoredCandidate(states=states[k], terms=dict(zip(names, values, strict=True)), total=cost)
            for k, values, cost in zip(order.tolist(), table, np.asarray(total, dtype=float)[order].tolist(), strict=True)
        )
        mean_path = ctx.mean_path_W  # the rho critic's occluders are these too
        goal = np.asarray(obs.goal_W, dtype=float)
        label = self._labeler.label(
            obs.robot, goal, states[best, :, :2], ctx.tracks, mean_path, ctx.v_max_mps, params.steps_per_primitive
        )
        humans = ctx.shared(observed_human_risk)
        extras.update(
            {
                "rho": 0.0,
                "cvar_peek": 0.0,
                "p_coll": float(ctx.p_static[best] + humans.p_coll[best]),
                "p_static": float(ctx.p_static[best]),
                "p_human": float(humans.p_coll[best]),
                "p_contact": float(humans.p_contact[best]),
                "failed_peek": 1.0 if label.failed_peek else 0.0,
            }
        )
        for critic in self.critics:
            extras.update(critic.extras(ctx, best))
        command = Command(float(states[best, 1, V]), float(states[best, 1, OMEGA]))
        view = None
        if ctx.failsafe is not None:
            stored = self.failsafe.store(ctx.failsafe, best, obs.time_s)
            margin = float(ctx.failsafe.verdict.margin_s[ctx.failsafe.group[best]])
            extras["failsafe_margin_s"] = min(margin, ctx.failsafe.field.cap_s)
            view = _failsafe_view(ctx.failsafe, stored.states[:, :2], stored.t_s, running=False)
        return PlanResult(
            command=command,
            maneuver=label.maneuver,
            chosen=candidates[0],
            candidates=candidates,
            predicted_W=samples,
            psi_W=psi,
            reason=f"predictor fallback: {fallback}" if fallback else "",
            extras=extras,
            failsafe=view,
        )

    def _run_contingency(
        self, obs: Observation, tick: FailsafeTick, samples: np.ndarray, psi: np.ndarray, extras: dict[str, float]
    ) -> PlanResult:
        """No candidate passed the fail-safe test: execute the stored contingency (or, with none
        stored since ``reset``, brake at the limit from here, candidate 0's ramps)."""
        params = self._params
        stored = self.failsafe.stored
        robot = obs.robot
        if stored is not None:
            command = stored.command_at(obs.time_s, params.dt_s)
            path, t_s = stored.remaining_W(obs.time_s), stored.t_s - (obs.time_s - stored.start_time_s)
            t_s = t_s[t_s >= -1e-9]
        else:
            limits = tick.limits.motion
            v = max(0.0, robot.v_mps - limits.a_brake_mps2 * params.dt_s)
            dw = limits.omega_acc_max_radps2 * params.dt_s
            w = max(0.0, robot.omega_radps - dw) if robot.omega_radps >= 0.0 else min(0.0, robot.omega_radps + dw)
            command = Command(v, w if v > 0.0 else 0.0)
            path, t_s = robot.position_W[None, :], np.zeros(1)
        why = "timed out" if tick.timed_out else "no admissible candidate"
        extras = {**extras, "failsafe_contingency": 1.0, "failsafe_margin_s": 0.0}
        return PlanResult(
            command=command,
            maneuver=Maneuver.STOP,
            predicted_W=samples,
            psi_W=psi,
            reason=f"fail-safe: {why}; running the stored contingency",
            extras=extras,
            failsafe=_failsafe_view(tick, path, t_s, running=True),
        )


def _failsafe_extras(tick: FailsafeTick) -> dict[str, float]:
    """The fail-safe's scalars of a tick (``PlanResult.extras``)."""
    return {
        "failsafe_v_bound_mps": tick.v_bound_mps,
        "failsafe_admissible": float(tick.admissible.sum()),
        "failsafe_contingency": 0.0,
        "failsafe_field_ms": tick.field_ms,
        "failsafe_check_ms": tick.check_ms,
    }


def _failsafe_view(tick: FailsafeTick, path_W: np.ndarray, t_s: np.ndarray, running: bool) -> FailsafeView:
    """The tick's test as plain arrays for display."""
    field = tick.field
    return FailsafeView(
        v_bound_mps=tick.v_bound_mps,
        running_contingency=running,
        admissible=int(tick.admissible.sum()),
        contingency_W=np.asarray(path_W, dtype=float),
        contingency_t_s=np.asarray(t_s, dtype=float),
        field_grid=field.grid,
        travel_time_s=np.minimum(field.time_s, field.cap_s).astype(np.float32),
        cap_s=field.cap_s,
        front_W=field.front_W(0.0),
    )


def _with_time(result: PlanResult, compute_ms: float) -> PlanResult:
    return dataclasses.replace(result, compute_ms=compute_ms)


def make_peek_planner(**overrides: Any) -> PeekPassPlanner:
    """The paper's peek-and-pass planner with the visibility-aware rho (credit for looking).

    Keyword overrides go to ``PlannerParams``.

    Raises: pydantic.ValidationError naming a bad field.
    """
    return PeekPassPlanner(PlannerParams(**overrides), name="peek")


def make_peek_frontier_planner(**overrides: Any) -> PeekPassPlanner:
    """``peek-frontier``: the peek planner as it was before the visibility-aware rho (frontier rho).

    The reference the benchmark and the regression checks measure the new term against.

    Raises: pydantic.ValidationError naming a bad field.
    """
    return PeekPassPlanner(PlannerParams(**overrides), name="peek-frontier", critics=NOPEEK_CRITICS)


def make_nopeek_planner(**overrides: Any) -> PeekPassPlanner:
    """The peek-off variant: the frontier-only rho (no credit for looking) with c3 high (unless overridden)."""
    overrides.setdefault("c3", NOPEEK_C3)
    return PeekPassPlanner(PlannerParams(**overrides), name="nopeek", critics=NOPEEK_CRITICS)

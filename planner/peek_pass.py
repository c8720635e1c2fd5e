"""The peek-and-pass planner: motion-primitive search under J = goal + collision + unseen risk.

Sharma & How, "Look Before You Leap: Socially Acceptable High-Speed Ground
Robot Navigation in Crowded Hallways" (§IV). Every tick:

1. roll the primitive tree out from the robot state (planner.primitives);
2. build the local costmap, visibility and frontier (planner.mapping);
3. sample each tracked human's future (planner.prediction);
4. sample hypothetical humans Psi on the frontier (planner.risk);
5. score every candidate with
   ``J = c1 * goal_linear_gain_m * mean_t ||x(t) - x_g|| + c2 (p_coll^0 + sum_i p_coll^i) + c3 rho``
   (the paper's goal term is ``c1 ||x(t_f) - x_g||^2``; docs/PLANNER.md says why it
   changed), where ``p_coll^i`` is a CVaR over human i's samples and
   ``rho = max(0, CVaR_alpha_peek(Psi) - eps_peek)``;
6. execute the first step of the cheapest feasible candidate (receding horizon).

One small term is added to the paper's J: ``c_heading max(0, -cos(heading
error))`` at the end of the horizon, zero unless the robot ends facing more
than 90 degrees away from the goal. Without it a robot that an evasive turn
left facing away from the goal sees no gain in turning back (turning in place
does not shorten any distance within 3 s) and stays stopped.

Two more departures, both in docs/PLANNER.md: the chance of touching a tracked
human is weighed again by ``c_contact`` (the goal term must never pay for a
likely collision), and the personal-space band around a standing human weighs
with the robot's squared speed (so the robot creeps past people who stand still
instead of stopping behind them for good).

Peeking is not programmed: a slow sideways move is cheap under rho and reveals
the space a walker hides, after which passing is cheap too. ``x_g`` is the
mission goal pulled to at most ``local_goal_m`` from the robot, so the weight
``c1`` means the same far from and close to the goal (a documented deviation).
The maneuver label is read off the chosen plan afterwards (planner.labels).
"""

from __future__ import annotations

import dataclasses
import logging
import time
from typing import Any

import numpy as np

from planner.config import NOPEEK_C3, PlannerParams
from planner.labels import ManeuverLabeler
from planner.mapping import StaticClearance, build_local_map, static_collision_prob, window_around
from planner.prediction.base import PredictionRequest, Predictor
from planner.prediction.cv import ConstantVelocityPredictor
from planner.prediction.factory import make_predictor
from planner.primitives import OMEGA, THETA, Limits, PrimitiveLibrary, V, build_library, rollout
from planner.risk import human_risk_terms, sample_hypothetical_humans, unseen_risk
from planner.state import Command, Observation, PlanResult, ScoredCandidate

log = logging.getLogger(__name__)

#: Candidates returned for display, best first.
TOP_CANDIDATES = 20
#: Observed positions handed to the predictor per human (S-GAN's usual 8).
HISTORY_STEPS = 8


def _histories(obs: Observation, dt_s: float) -> np.ndarray:
    """``(H, K, 2)`` histories at spacing ``dt_s``, oldest first, extrapolated back with the
    track's velocity where the observed history is shorter."""
    out = np.empty((len(obs.tracks), HISTORY_STEPS, 2))
    t_dst = -dt_s * np.arange(HISTORY_STEPS - 1, -1, -1)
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


def _heading_error_cost(final: np.ndarray, goal_W: np.ndarray) -> np.ndarray:
    """How much each final heading faces away from the goal: ``max(0, -cos(error))``,
    0 while the goal is less than 90 degrees off; faded out from 3 m to 1 m before
    the goal, where arriving matters and the bearing means little.

    Args:
        final: ``(N, 5)`` final rollout rows.
        goal_W: ``(2,)`` [m].
    """
    to_goal = goal_W[None, :] - final[:, :2]
    dist = np.hypot(to_goal[:, 0], to_goal[:, 1])
    bearing = np.arctan2(to_goal[:, 1], to_goal[:, 0])
    fade = np.clip((dist - 1.0) / 2.0, 0.0, 1.0)
    return np.asarray(np.maximum(0.0, -np.cos(final[:, THETA] - bearing)) * fade, dtype=float)


def _cv_predictor(params: PlannerParams) -> ConstantVelocityPredictor:
    """The cv predictor with the parameters' noise caps (also the stand-in for a failing one)."""
    return ConstantVelocityPredictor(
        lateral_sigma_cap_mps=params.cv_lateral_sigma_cap_mps, speed_sigma_cap_mps=params.cv_speed_sigma_cap_mps
    )


def _goal_cost(xy: np.ndarray, goal_W: np.ndarray, linear_gain_m: float | None) -> np.ndarray:
    """``(N,)`` mean over the horizon of the squared distance to the goal, or of
    ``linear_gain_m`` times the distance.

    Args:
        xy: ``(N, T, 2)`` rollout positions [m].
        goal_W: ``(2,)`` the (local) goal [m].
        linear_gain_m: None for the squared distance.
    """
    squared = ((xy - goal_W) ** 2).sum(axis=-1)
    if linear_gain_m is None:
        return np.asarray(squared.mean(axis=1), dtype=float)
    return np.asarray(linear_gain_m * np.sqrt(squared).mean(axis=1), dtype=float)


def _tick_seed(params: PlannerParams, obs: Observation) -> int:
    """Deterministic per-tick seed: same observation and parameters, same samples."""
    return int(params.seed * 1_000_003 + int(round(obs.time_s * 1000.0))) % (2**32)


class PeekPassPlanner:
    """The paper's planner (``peek``), or its peek-off variant with c3 high (``nopeek``).

    Args:
        params: planner parameters (defaults: ``PlannerParams()``).
        name: registry name reported by the planner.

    Attributes:
        name: planner name.
        predictor_name: predictor that produced the last prediction.
    """

    def __init__(self, params: PlannerParams | None = None, name: str = "peek") -> None:
        self.name = name
        self._params = params if params is not None else PlannerParams()
        self._predictors: dict[tuple[Any, ...], Predictor] = {}
        self._library_key: tuple[Any, ...] | None = None
        self._library: PrimitiveLibrary | None = None
        self._labeler = ManeuverLabeler()
        self._clearance = StaticClearance()
        self.predictor_name = ""

    # -- parameters ------------------------------------------------------------
    @property
    def params(self) -> PlannerParams:
        """The parameters the next ``plan`` uses."""
        return self._params

    def update_params(self, changes: dict[str, Any]) -> PlannerParams:
        """Validate ``changes`` and swap them in for the next ``plan``.

        A newly chosen predictor is built here, before the swap, so that loading
        it (torch and weights for ``sgan``) does not stall a control tick.

        Raises: pydantic.ValidationError naming the field; the old parameters stay.
        """
        new = self._params.with_changes(changes)
        self._get_predictor(new)
        self._params = new
        return new

    def reset(self) -> None:
        """Forget per-episode memory (label history)."""
        self._labeler.reset()

    # -- the tick ----------------------------------------------------------------
    def plan(self, obs: Observation) -> PlanResult:
        """One tick; never raises (failures stop the robot and say why)."""
        start = time.perf_counter()
        params = self._params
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
        return self._library

    def _predict(self, obs: Observation, params: PlannerParams, seed: int) -> tuple[np.ndarray, str]:
        """Samples ``(H, S, T, 2)`` and a fallback reason ('' when the chosen predictor ran)."""
        request = PredictionRequest(
            histories_W=_histories(obs, params.dt_s),
            dt_s=params.dt_s,
            horizon_steps=params.horizon_steps,
            samples=params.prediction_samples,
            seed=seed,
        )
        predictor = self._get_predictor(params)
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

        v_max = min(params.v_max_mps or np.inf, obs.v_max_mps)
        limits = Limits.from_params(params, float(v_max))
        library = self._get_library(params, limits)
        t_steps = params.horizon_steps
        states = rollout(library, robot, limits, t_steps)
        xy, speed = states[:, 1:, :2], states[:, 1:, V]

        # Hypothetical humans that matter start within reach of a candidate before the
        # time discount has faded their conflicts (two time constants).
        margin = params.human_top_speed_mps * min(params.horizon_s, 2.0 * params.psi_time_constant_s)
        margin = max(margin, params.inflation_m + obs.robot_radius_m) + params.costmap_resolution_m
        local = build_local_map(
            obs,
            window_around(states[:, :, :2], margin),
            params.costmap_resolution_m,
            params.inflation_m,
            params.inflation_peak,
            static_clearance=self._clearance,
        )
        p_static = static_collision_prob(local, xy)
        # Rollouts that hit a wall are out whatever else they do: score the rest only.
        free = np.flatnonzero(p_static < 1.0)
        xy_f, speed_f = xy[free], speed[free]
        prefix = library.shared_prefix.subset(free)

        seed = _tick_seed(params, obs)
        samples, fallback = self._predict(obs, params, seed)
        contact = np.array([obs.robot_radius_m + t.radius_m for t in obs.tracks])
        floor = params.human_band_speed_floor
        band_weight = human_weight = None
        if floor < 1.0:
            # The band (personal space, not contact) counts in proportion to the faster
            # of the robot and the human: creeping past a standing walker is allowed.
            v_ref = max(float(v_max), 1e-6)
            share = np.clip(speed_f / v_ref, 0.0, 1.0) ** params.human_band_speed_power
            band_weight = np.maximum(floor, share)
            walking = params.human_band_walking_mps
            human_weight = np.array([min(1.0, float(np.hypot(*t.velocity_W)) / walking) for t in obs.tracks])
        p_each, touch_each = human_risk_terms(
            xy_f,
            samples,
            contact,
            params.human_band_m,
            params.alpha_coll,
            prefix=prefix,
            band_weight=band_weight,
            human_weight=human_weight,
            alpha_contact=params.alpha_contact,
        )

        rng = np.random.default_rng([seed, 1])
        psi = sample_hypothetical_humans(
            local.frontier_W,
            local.frontier_normal_W,
            params.psi_samples,
            params.human_top_speed_mps,
            params.psi_min_speed_fraction,
            params.psi_spread_rad,
            t_steps,
            params.dt_s,
            params.costmap_resolution_m,
            rng,
            walls=((local.grid, local.occupied), (obs.grid, np.asarray(obs.static_occupied, dtype=bool))),
        )
        rho_f, risk_f = unseen_risk(
            xy_f,
            speed_f,
            psi,
            obs.robot_radius_m + params.human_radius_m,
            params.psi_band_m,
            float(v_max),
            params.psi_time_constant_s,
            params.dt_s,
            params.alpha_peek,
            params.eps_peek,
            prefix=prefix,
        )
        n = library.size
        p_human, p_contact, rho, risk = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
        p_human[free] = p_each.sum(axis=1)
        p_contact[free] = touch_each.sum(axis=1)
        rho[free], risk[free] = rho_f, risk_f

        here = state[:2]
        to_goal = goal - here
        dist = float(np.linalg.norm(to_goal))
        local_goal = here + to_goal * min(1.0, params.local_goal_m / max(dist, 1e-9))
        goal_term = params.c1 * _goal_cost(xy, local_goal, params.goal_linear_gain_m)
        heading_term = params.c_heading * _heading_error_cost(states[:, -1], local_goal)
        static_term = params.c2 * p_static
        human_term = params.c2 * p_human + params.c_contact * p_contact
        rho_term = params.c3 * rho
        total = goal_term + heading_term + static_term + human_term + rho_term

        feasible = (p_static < 1.0) & np.isfinite(total)
        extras: dict[str, float] = {
            "n_candidates": float(n),
            "n_feasible": float(feasible.sum()),
            "n_psi": float(psi.shape[0]),
            "failed_peek": 0.0,
            "predictor_fallback": 1.0 if fallback else 0.0,
        }
        if not feasible.any():
            result = PlanResult.stopped("no feasible candidate (every rollout hits a static obstacle)")
            return dataclasses.replace(result, predicted_W=samples, psi_W=psi, extras=extras)

        masked = np.where(feasible, total, np.inf)
        order = np.argsort(masked, kind="stable")[: min(TOP_CANDIDATES, int(feasible.sum()))]
        best = int(order[0])

        def scored(k: int) -> ScoredCandidate:
            terms = {
                "goal": float(goal_term[k]),
                "heading": float(heading_term[k]),
                "static": float(static_term[k]),
                "human": float(human_term[k]),
                "rho": float(rho_term[k]),
            }
            return ScoredCandidate(states=states[k], terms=terms, total=float(total[k]))

        candidates = tuple(scored(int(k)) for k in order)
        mean_path = samples.mean(axis=1) if samples.shape[0] else np.zeros((0, t_steps, 2))
        label = self._labeler.label(
            robot, goal, states[best, :, :2], obs.tracks, mean_path, float(v_max), params.steps_per_primitive
        )
        extras.update(
            {
                "rho": float(rho[best]),
                "cvar_peek": float(risk[best]),
                "p_coll": float(p_static[best] + p_human[best]),
                "p_static": float(p_static[best]),
                "p_human": float(p_human[best]),
                "p_contact": float(p_contact[best]),
                "failed_peek": 1.0 if label.failed_peek else 0.0,
            }
        )
        command = Command(float(states[best, 1, V]), float(states[best, 1, OMEGA]))
        return PlanResult(
            command=command,
            maneuver=label.maneuver,
            chosen=candidates[0],
            candidates=candidates,
            predicted_W=samples,
            psi_W=psi,
            reason=f"predictor fallback: {fallback}" if fallback else "",
            extras=extras,
        )


def _with_time(result: PlanResult, compute_ms: float) -> PlanResult:
    return dataclasses.replace(result, compute_ms=compute_ms)


def make_peek_planner(**overrides: Any) -> PeekPassPlanner:
    """The paper's peek-and-pass planner; keyword overrides go to ``PlannerParams``.

    Raises: pydantic.ValidationError naming a bad field.
    """
    return PeekPassPlanner(PlannerParams(**overrides), name="peek")


def make_nopeek_planner(**overrides: Any) -> PeekPassPlanner:
    """The peek-off variant: the same planner with c3 high (unless overridden)."""
    overrides.setdefault("c3", NOPEEK_C3)
    return PeekPassPlanner(PlannerParams(**overrides), name="nopeek")

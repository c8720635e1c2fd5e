"""Headless episodes: one planner against one simulated scenario, and ``peekpass run``.

The loop is the pipeline of Sharma & How ("Look Before You Leap") without the
app: ``observe -> plan -> govern -> send -> advance`` every ``dt_s`` until the
robot reaches the far end, collides or runs out of time. By default it runs the
shipped stack: the planner and the safety governor (``safety.SafetyGovernor``
with ``serve``'s default limits, its fail-safe included) in simulated time, with
no wall-clock deadlines; ``raw=True`` runs the planner alone (no governor, and
the planner's ``failsafe=0``). Every result's metrics carry ``stack``
(``"shipped"`` or ``"raw"``) and, shipped, ``governor_clips`` (ticks where the
governor's fail-safe changed the command), ``governor_admitted_clips`` (of
those, ticks where the planner's own test had admitted the plan) and ``governor_steers`` (of
those, ticks where it steered a command refused only for a wall). Besides the simulator's
ground-truth metrics (``sim.metrics``) the runner records each tick's
``PlanResult.maneuver`` label and adds:

- ``time_in_<label>_s`` for every ``planner.state.Maneuver`` label: ticks
  labelled so, times ``dt_s`` [s];
- ``peeks``: PEEK segments entered (a tick labelled PEEK after one that was not);
- ``failed_peeks``: the sum over ticks of ``PlanResult.extras["failed_peek"]``
  (the planner flags a merge back behind the human it peeked past);
- ``panic_dodges``: dodges judged rear-end panic by a counterfactual re-plan
  without the rear humans' predictions (``experiments.panic``), None for
  planners without predictions or with ``panic=False``;
- ``planner_ms_mean`` / ``planner_ms_max``: planning time per tick [ms]
  (wall-clock, so they are left out of ``deterministic_metrics``);
- ``governor_ms_mean`` / ``governor_ms_max``: the governor's time per tick [ms]
  (wall-clock; None with ``raw``);
- ``oncoming_gone_by_s``: in scenes with placed walkers of role
  ``"oncoming"`` (``demo-oncoming``), the time of the first tick whose
  observation has every one of them behind the robot along the route (or
  out of the hallway), None if that never happened; absent in other scenes.
  Ticks are labelled at the same observation times, so R5's rule "the pass
  starts only after the oncoming walker has gone by" compares it with the
  first PASS tick of the maneuver timeline.

With ``perception=PerceptionConfig(mode="tracker", ...)`` (``peekpass run
--perception tracker``) the planner's tracks come from the lidar tracker
through its fault model instead of the simulator's visible humans; the
metrics then carry ``perception`` and the fault parameters
(``perception_miss_rate``, ``perception_false_positives``,
``perception_position_noise_m``, ``perception_latency_s``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from experiments.errors import UsageError
from experiments.panic import PanicMeter, measures_panic
from experiments.rear_contacts import RearContactMeter
from perception import FaultParams, PerceptionConfig
from planner.config import PlannerParams
from planner.prediction.factory import PREDICTORS, UnknownPredictorError
from planner.prediction.rear_yield import REAR_MODELS
from planner.registry import (
    PREDICTING_PLANNERS,
    UnknownPlannerError,
    make_episode_planner,
    make_planner,
    uses_predictor,
)
from planner.state import Maneuver, Observation, Planner, PlanResult, TunablePlanner
from safety import Decision, SafetyGovernor, SafetyLimits, admitted, hidden_speed_bound
from sim.backend import SimBackend
from sim.scenarios import Scenario, ScenarioError, make_scenario, with_crowd_model
from sim.steering import REAR_WALKERS

#: ``metrics["stack"]``: planner + governor as ``serve`` runs them, or the planner alone.
STACKS = ("shipped", "raw")

#: Metrics that depend on wall-clock time, not on the seed.
TIMING_KEYS = ("planner_ms_mean", "planner_ms_max", "governor_ms_mean", "governor_ms_max")

#: called after every tick's advance with the backend, the planner, the tick's
#: observation, its plan and the governor's decision (None on the raw stack; ``peekpass run
#: --record`` records through it)
TickHook = Callable[[SimBackend, Planner, Observation, PlanResult, Decision | None], None]


@dataclass(frozen=True)
class EpisodeResult:
    """One finished episode.

    Attributes:
        metrics: flat JSON-able metrics (scenario, planner, seed, human_speed, ...).
        trajectory: ``(T+1, 5)`` robot states ``(x, y, theta, v, omega)`` per tick.
        maneuvers: label of each tick's plan.
        wall_time_s: wall-clock duration of the episode [s].
    """

    metrics: dict[str, Any]
    trajectory: np.ndarray
    maneuvers: tuple[str, ...] = field(default=())
    wall_time_s: float = 0.0

    @property
    def deterministic_metrics(self) -> dict[str, Any]:
        """``metrics`` without the wall-clock timing entries."""
        return {k: v for k, v in self.metrics.items() if k not in TIMING_KEYS}

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return float(self.metrics["elapsed_s"]) / self.wall_time_s if self.wall_time_s > 0 else float("inf")


def run_episode(
    scenario: str | Scenario,
    planner: str | Planner,
    *,
    seed: int = 0,
    human_speed: float | None = None,
    width_m: float | None = None,
    density: float | None = None,
    max_time_s: float | None = None,
    dt_s: float = 0.1,
    progress: bool = False,
    predictor: str | None = None,
    on_tick: TickHook | None = None,
    panic: bool = True,
    rear_walkers: str | None = None,
    rear_model: str | None = None,
    hold_m: float | None = None,
    perception: PerceptionConfig | None = None,
    raw: bool = False,
    crowd_model: str | None = None,
    walker_speed_limit: float | None = None,
    hidden_speed_bound: float | None = None,
) -> EpisodeResult:
    """Run one episode to success, collision, stuck or timeout (``sim.backend.SimBackend.outcome``).

    Args:
        scenario: a name from ``sim.scenarios.SCENARIOS`` or a ``Scenario``.
        planner: a name from ``planner.registry`` or a Planner object (a planner given by
            name that samples draws with ``seed``: ``planner.registry.make_episode_planner``).
        seed: seed of the scenario's random crowd and sensor noise, and of a named planner's samples.
        human_speed, width_m, density: scenario overrides (names only).
        max_time_s: episode time limit [s] (None: the scenario's).
        dt_s: control period [s].
        progress: show a tqdm bar of simulated time on stderr.
        predictor: human predictor of a planner given by name
            (``planner.prediction.factory.PREDICTORS``; None: the planner's
            default). The metrics then carry ``predictor``, the one that ran.
        on_tick: called after each tick's advance (``TickHook``).
        panic: measure ``panic_dodges`` (``experiments.panic``); False (or a
            planner without predictions) reports None. The episode itself is
            the same either way.
        rear_walkers: how walkers behind a slower body behave
            (``sim.steering.REAR_WALKERS``; None: the scenario's, ``legacy``).
            Every episode reports ``rear_contacts`` and ``robot_rear_contacts``
            (``experiments.rear_contacts``).
        rear_model: rear model of a planner given by name
            (``planner.prediction.rear_yield.REAR_MODELS``; None: the planner's).
        hold_m: hold distance of a forced-emergence scene given by name
            (``sim.emergence``; None: the scene's default).
        perception: where the planner's tracks come from (None: truth).
        raw: run the planner alone: no governor, and a planner with ``PlannerParams`` gets
            ``failsafe=0`` (a Planner object given is changed so). False: the shipped stack,
            planner + ``SafetyGovernor(SafetyLimits())`` ticking in simulated time.
        crowd_model: who moves the people (``sim.scenarios.CROWD_MODELS``; None: the
            scenario's, ``social-force``). The metrics carry ``crowd_model`` when it is not the
            built-in social force (``replay`` for a replayed recording).
        walker_speed_limit: every simulated person's speed at most this [m/s]
            (``Scenario.walker_speed_limit_mps``; None: the scenario's). The metrics carry
            ``walker_speed_limit_mps`` when one is set.
        hidden_speed_bound: the fail-safe's top speed of a hidden person [m/s], for the planner
            (``PlannerParams.hidden_speed_bound_mps`` of a planner that has it) and as the
            governor's deploy-time floor (``SafetyLimits.hidden_speed_bound_mps``), as a robot
            deployed with ``PEEKPASS_HIDDEN_SPEED_BOUND_MPS`` at this value and the planner at the
            same (None: both at their defaults). The metrics carry ``hidden_speed_bound_mps`` when
            one is set.

    Raises:
        ScenarioError: unknown scenario or bad parameter.
        UnknownPlannerError: unknown planner name.
        UnknownPredictorError: unknown predictor, a planner that takes none, or
            a predictor with a Planner object.
        ValueError: non-positive ``dt_s`` or ``max_time_s``.
    """
    if not dt_s > 0:
        raise ValueError(f"dt_s must be > 0, got {dt_s}")
    if max_time_s is not None and not max_time_s > 0:
        raise ScenarioError(f"max_time must be > 0, got {max_time_s:g}")
    if isinstance(scenario, str):
        scenario = make_scenario(
            scenario, seed=seed, human_speed=human_speed, width_m=width_m, density=density, hold_m=hold_m
        )
    if max_time_s is not None:
        scenario = dataclasses.replace(scenario, max_time_s=float(max_time_s))
    if rear_walkers is not None:
        if rear_walkers not in REAR_WALKERS:
            raise ScenarioError(f"unknown rear_walkers {rear_walkers!r}; valid: {', '.join(REAR_WALKERS)}")
        scenario = dataclasses.replace(scenario, rear_walkers=rear_walkers)
    if crowd_model is not None:
        scenario = with_crowd_model(scenario, crowd_model)
    if walker_speed_limit is not None:
        if not (math.isfinite(walker_speed_limit) and walker_speed_limit > 0.0):
            raise ScenarioError(f"walker_speed_limit must be > 0, got {walker_speed_limit:g}")
        if scenario.crowd_model != "social-force" or scenario.replay is not None:
            raise ScenarioError("a walker speed limit applies to the built-in social-force crowd only")
        scenario = dataclasses.replace(scenario, walker_speed_limit_mps=float(walker_speed_limit))
    if hidden_speed_bound is not None and not (math.isfinite(hidden_speed_bound) and hidden_speed_bound > 0.0):
        raise ValueError(f"hidden_speed_bound must be > 0, got {hidden_speed_bound:g}")
    plan_obj = _build_planner(planner, seed, predictor, rear_model)
    if hidden_speed_bound is not None:
        _with_hidden_speed_bound(plan_obj, float(hidden_speed_bound))
    if raw:
        _without_failsafe(plan_obj)
    plan_obj.reset()
    limits = SafetyLimits() if hidden_speed_bound is None else SafetyLimits(hidden_speed_bound_mps=float(hidden_speed_bound))
    governor = None if raw else SafetyGovernor(limits)
    backend = SimBackend(scenario, perception=perception)
    labels: list[str] = []
    states = [_row(backend)]
    failed_peeks = 0.0
    plan_ms: list[float] = []
    govern_ms: list[float] = []
    oncoming = [i for i, h in enumerate(scenario.placed) if h.role == "oncoming"]
    gone_by_s: float | None = None
    meter = PanicMeter(dt_s) if panic and measures_panic(plan_obj) else None
    rear = RearContactMeter(dt_s)
    bar = _progress_bar(scenario.max_time_s) if progress else None
    start = time.perf_counter()
    with backend:
        while not backend.done:
            obs = backend.observe()
            if oncoming and gone_by_s is None and _behind_robot(backend, oncoming):
                gone_by_s = round(float(backend.time_s), 6)
            t0 = time.perf_counter()
            result = plan_obj.plan(obs)
            plan_ms.append((time.perf_counter() - t0) * 1e3)
            command = result.command
            decision = None
            if governor is not None:
                t1 = time.perf_counter()
                decision = _govern(governor, plan_obj, obs, result, dt_s)
                command = decision.command
                govern_ms.append((time.perf_counter() - t1) * 1e3)
            if meter is not None:
                meter.tick(backend, plan_obj, obs, command)
            backend.send(command)
            backend.advance(dt_s)
            rear.tick(backend)
            if on_tick is not None:
                on_tick(backend, plan_obj, obs, result, decision)
            labels.append(str(result.maneuver))
            failed_peeks += float(result.extras.get("failed_peek", 0.0))
            states.append(_row(backend))
            if bar is not None:
                bar.update(dt_s)
        metrics: dict[str, Any] = backend.metrics()
    wall = time.perf_counter() - start
    if bar is not None:
        bar.close()
    metrics["planner"] = getattr(plan_obj, "name", type(plan_obj).__name__)
    metrics["stack"] = "raw" if raw else "shipped"
    if scenario.walker_speed_limit_mps is not None:
        metrics["walker_speed_limit_mps"] = scenario.walker_speed_limit_mps
    if hidden_speed_bound is not None:
        metrics["hidden_speed_bound_mps"] = float(hidden_speed_bound)
    if scenario.replay is not None or scenario.crowd_model != "social-force":
        metrics["crowd_model"] = "replay" if scenario.replay is not None else scenario.crowd_model
    metrics["governor_clips"] = None if governor is None else governor.failsafe_clips
    metrics["governor_admitted_clips"] = None if governor is None else governor.admitted_clips
    metrics["governor_steers"] = None if governor is None else governor.failsafe_steers
    metrics["dt_s"] = dt_s
    metrics["ticks"] = len(labels)
    metrics.update(_maneuver_metrics(labels, dt_s))
    metrics["failed_peeks"] = int(round(failed_peeks))
    metrics["dodge_episodes"] = None if meter is None else meter.dodges
    metrics["panic_dodges"] = None if meter is None else meter.panic_dodges
    metrics["rear_contacts"] = rear.rear_contacts
    metrics["robot_rear_contacts"] = rear.robot_rear_contacts
    metrics["planner_ms_mean"] = float(np.mean(plan_ms)) if plan_ms else 0.0
    metrics["planner_ms_max"] = float(np.max(plan_ms)) if plan_ms else 0.0
    metrics["governor_ms_mean"] = float(np.mean(govern_ms)) if govern_ms else None
    metrics["governor_ms_max"] = float(np.max(govern_ms)) if govern_ms else None
    if oncoming:
        metrics["oncoming_gone_by_s"] = gone_by_s
    if perception is not None and perception.mode == "tracker":
        metrics.update(perception_metrics(perception))
    if predictor is not None:
        metrics["predictor"] = str(getattr(plan_obj, "predictor_name", "")) or predictor
    return EpisodeResult(metrics=metrics, trajectory=np.array(states), maneuvers=tuple(labels), wall_time_s=wall)


def perception_metrics(config: PerceptionConfig) -> dict[str, Any]:
    """The metrics entries naming a tracker episode's perception and its faults."""
    f = config.faults
    return {"perception": config.mode, "perception_miss_rate": f.miss_rate,
            "perception_false_positives": f.false_positives_per_scan,
            "perception_position_noise_m": f.position_noise_m, "perception_latency_s": f.latency_s}


def perception_from_args(args: argparse.Namespace) -> PerceptionConfig | None:
    """``--perception`` and its fault options as a config (None for truth, today's path).

    Raises:
        ValueError: a fault parameter out of range (naming it).
    """
    mode = getattr(args, "perception", None) or "truth"
    if mode == "truth":
        return None
    d = FaultParams()
    faults = FaultParams(
        miss_rate=d.miss_rate if getattr(args, "miss_rate", None) is None else float(args.miss_rate),
        false_positives_per_scan=(d.false_positives_per_scan if getattr(args, "false_positives", None) is None
                                  else float(args.false_positives)),
        position_noise_m=d.position_noise_m if getattr(args, "position_noise", None) is None else float(args.position_noise),
        latency_s=d.latency_s if getattr(args, "latency", None) is None else float(args.latency),
    )
    return PerceptionConfig(mode="tracker", faults=faults)


def _without_failsafe(planner: Planner) -> None:
    """``failsafe=0`` on a planner with ``PlannerParams`` that has it on (the raw stack)."""
    if isinstance(planner, TunablePlanner):
        params = planner.params
        if isinstance(params, PlannerParams) and params.failsafe:
            planner.set_params(params.with_changes({"failsafe": 0}))


def _with_hidden_speed_bound(planner: Planner, bound_mps: float) -> None:
    """``hidden_speed_bound_mps`` of a planner with ``PlannerParams`` set to ``bound_mps``."""
    if isinstance(planner, TunablePlanner):
        params = planner.params
        if isinstance(params, PlannerParams):
            planner.set_params(params.with_changes({"hidden_speed_bound_mps": bound_mps}))


def _params_of(planner: Planner) -> object:
    """The planner's parameter model (None when it has none)."""
    return planner.params if isinstance(planner, TunablePlanner) else None


def _govern(governor: SafetyGovernor, planner: Planner, obs: Observation, plan: PlanResult, dt_s: float) -> Decision:
    """The governor's decision on this tick's plan, at the observation's simulated time."""
    now = float(obs.time_s)
    governor.planner_command(plan.command, now)
    decision = governor.govern(
        now, obs.robot, obs.tracks, obs.robot_radius_m, (), hold_s=dt_s, obs=obs,
        admitted=admitted(plan), hidden_speed_bound_mps=hidden_speed_bound(_params_of(planner)),
    )
    return decision


def _build_planner(planner: str | Planner, seed: int, predictor: str | None, rear_model: str | None = None) -> Planner:
    """The planner object; one given by name samples with the episode's ``seed`` and gets ``predictor`` and ``rear_model``.

    Raises: UnknownPlannerError; UnknownPredictorError (see :func:`run_episode`).
    """
    if predictor is None and rear_model is None:
        return make_episode_planner(planner, seed) if isinstance(planner, str) else planner
    if predictor is not None and predictor not in PREDICTORS:
        raise UnknownPredictorError(f"unknown predictor {predictor!r}; valid predictors: {', '.join(PREDICTORS)}")
    if rear_model is not None and rear_model not in REAR_MODELS:
        raise UnknownPredictorError(f"unknown rear model {rear_model!r}; valid rear models: {', '.join(REAR_MODELS)}")
    if not isinstance(planner, str):
        raise UnknownPredictorError("a predictor is chosen with a planner name, not a Planner object")
    if not uses_predictor(planner):
        make_planner(planner)  # an unknown name fails here, naming the valid planners
        raise UnknownPredictorError(
            f"planner {planner!r} takes no predictor; planners with one: {', '.join(sorted(PREDICTING_PLANNERS))}"
        )
    choices = {k: v for k, v in (("predictor", predictor), ("rear_model", rear_model)) if v is not None}
    return make_episode_planner(planner, seed, **choices)


def _behind_robot(backend: SimBackend, slots: list[int]) -> bool:
    """Whether each placed walker in ``slots`` is behind the robot along the route, or gone from the hallway.

    A slot keeps its placed walker while its id equals its index (a walker
    who leaves is replaced under a new id).
    """
    crowd = backend.crowd
    s = backend.robot_state
    robot_along_m = backend.route.locate(np.array([s.x_m, s.y_m])).along_m
    for i in slots:
        if crowd.active[i] and crowd.ids[i] == i and backend.route.locate(crowd.positions_W[i]).along_m >= robot_along_m:
            return False
    return True


def _row(backend: SimBackend) -> tuple[float, float, float, float, float]:
    s = backend.robot_state
    return (s.x_m, s.y_m, s.theta_rad, s.v_mps, s.omega_radps)


def _maneuver_metrics(labels: list[str], dt_s: float) -> dict[str, float | int]:
    out: dict[str, float | int] = {}
    for m in Maneuver:
        out[f"time_in_{m.value.lower()}_s"] = round(sum(1 for lab in labels if lab == m.value) * dt_s, 4)
    peek = Maneuver.PEEK.value
    out["peeks"] = sum(1 for i, lab in enumerate(labels) if lab == peek and (i == 0 or labels[i - 1] != peek))
    return out


def _progress_bar(total_s: float) -> Any:
    from tqdm import tqdm

    return tqdm(total=total_s, unit="sim s", file=sys.stderr, leave=False, bar_format="{l_bar}{bar}| {n:.1f}/{total:.0f} sim s")


def cli_run(args: argparse.Namespace, on_tick: TickHook | None = None) -> int:
    """``peekpass run``: one episode, metrics printed as JSON (``--json``) or a table.

    ``on_tick`` is passed to ``run_episode`` (the app's ``--record`` uses it).

    Raises:
        app.cli.UsageError: unknown scenario or planner (listing the valid
            names) or a bad parameter (naming it).
    """
    try:
        perception = perception_from_args(args)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    try:
        result = run_episode(
            args.scenario,
            args.planner,
            seed=args.seed,
            human_speed=args.human_speed,
            width_m=args.width,
            density=args.density,
            max_time_s=getattr(args, "max_time", None),
            progress=not args.json and sys.stderr.isatty(),
            predictor=getattr(args, "predictor", None),
            on_tick=on_tick,
            rear_walkers=getattr(args, "rear_walkers", None),
            rear_model=getattr(args, "rear_model", None),
            perception=perception,
            raw=bool(getattr(args, "raw", False)),
            crowd_model=getattr(args, "crowd_model", None),
        )
    except (ScenarioError, UnknownPlannerError, UnknownPredictorError) as exc:
        raise UsageError(_cli_message(str(exc))) from None
    if args.json:
        print(json.dumps(result.metrics, sort_keys=True))
    else:
        width = max(len(k) for k in result.metrics)
        for key in sorted(result.metrics):
            value = result.metrics[key]
            text = f"{value:.3f}" if isinstance(value, float) else str(value)
            print(f"{key:<{width}}  {text}")
        print(f"{'real_time_factor':<{width}}  {result.real_time_factor:.1f}")
        print(f"stack: {result.metrics['stack']}")
    return 0


def _cli_message(text: str) -> str:
    """Use the CLI's flag names in messages about scenario parameters."""
    for name, flag in (("human_speed", "--human-speed"), ("width_m", "--width"), ("density", "--density"), ("max_time", "--max-time")):
        if text.startswith(name + " "):
            return f"{flag} ({name}) {text[len(name) + 1:]}"
    return text

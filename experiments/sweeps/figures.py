"""The paper's figures as sweeps: which episodes each one needs.

Each ``Figure`` names the claim it tests (R1-R5 of Sharma & How, see
docs/RESULTS.md) and builds its list of ``EpisodeConfig``; the plot and the
summary for it live in ``plots`` and ``summary``. ``--quick`` shrinks every
figure (fewer speeds and seeds, the short hallway, tighter time limits) so all
of them together run in a few minutes; the full versions are the paper's grids.

Reference: A. Sharma and J. P. How, "Look Before You Leap: Socially Acceptable
High-Speed Ground Robot Navigation in Crowded Hallways", §V (simulation) and
§VI (hardware).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from experiments.sweeps.config import EpisodeConfig
from perception import FaultParams, parse_perception_spec, perception_spec


@dataclass(frozen=True)
class SweepOptions:
    """How large a sweep to build.

    Attributes:
        quick: the shrunken version (CI-sized).
        seeds: seeds per cell, None for the figure's default.
        env: ``"peekpass"`` or ``"highway"`` (only ``laned`` runs in highway-env).
        c1: the peek planner's default goal weight (R1 scales it).
        c3: the peek planner's default unseen-risk weight (R1 scales it).
        vary: which weights R1 scales to move the ratio 1/(c1 c3): ``"both"``
            (each by the square root of the factor), ``"c1"`` or ``"c3"`` alone.
        speeds: walker speeds replacing the figure's grid [m/s] (None: the grid).
        scenarios: scenarios replacing the figure's (None: the figure's).
        max_time_s: episode time limit replacing the figure's [s] (None: the figure's).
        first_seed: the first seed of every cell (None: ``EVAL_SEED_START``, the evaluation
            range of docs/DESIGN.md §4; below 1000 for tuning runs).
        predictors: human predictors run as arms of the peek-family planners
            (None: the planners' default only).
        rear_models: rear models of the prediction run as arms of the peek-family
            planners (``planner.prediction.rear_yield.REAR_MODELS``; None: the
            planners' default only, or both in the ``rear`` figure).
        holds: hold distances replacing the emergence figure's grid [m] (None: the grid).
        perception: a ``perception.perception_spec`` text: every episode's planner gets the
            lidar tracker's tracks with those faults (None: truth; the ``perception`` figure
            takes its faults but the missed-detection rate from it).
        raw: run the planner alone (``EpisodeConfig.stack == "raw"``) instead of the shipped stack.
        miss_rates: the perception figure's tracker arms, missed-detection rates replacing
            ``MISS_RATES`` (None: those; the truth arm always runs).
        crowd_model: who moves the simulated people in every episode (``sim.scenarios.CROWD_MODELS``;
            None: the built-in social force).
        walker_speed_limit_mps: every simulated person's speed at most this in every episode
            [m/s] (None: the crowd's own cap); e.g. R6's scenes with every hidden walker within
            the planner's hidden-speed bound.
        hidden_speed_bound_mps: the fail-safe's hidden-speed bound of planner and governor in
            every episode [m/s] (None: the defaults, 1.5); a sweep of the bound runs one per value.
        planners: the figure's planners to run (None: all of them).
        planner_overrides: ``PlannerParams`` values set in every peek-family episode
            (``peekpass sweep --set NAME=VALUE``), sorted by name; the baselines take none.
    """

    quick: bool = False
    seeds: int | None = None
    env: str = "peekpass"
    c1: float = 1.0
    c3: float = 1.0
    vary: str = "both"
    speeds: tuple[float, ...] | None = None
    scenarios: tuple[str, ...] | None = None
    max_time_s: float | None = None
    first_seed: int | None = None
    predictors: tuple[str, ...] | None = None
    rear_models: tuple[str, ...] | None = None
    holds: tuple[float, ...] | None = None
    perception: str | None = None
    raw: bool = False
    miss_rates: tuple[float, ...] | None = None
    crowd_model: str | None = None
    walker_speed_limit_mps: float | None = None
    hidden_speed_bound_mps: float | None = None
    planners: tuple[str, ...] | None = None
    planner_overrides: tuple[tuple[str, float], ...] = ()

    def seed_range(self, full: int, quick: int = 1) -> range:
        """``seeds`` (or the figure's full / quick count) consecutive seeds from ``first_seed``."""
        count = self.seeds if self.seeds is not None else (quick if self.quick else full)
        start = EVAL_SEED_START if self.first_seed is None else self.first_seed
        return range(start, start + count)

    def pick_speeds(self, full: tuple[float, ...], quick: tuple[float, ...]) -> tuple[float, ...]:
        return self.speeds if self.speeds is not None else (quick if self.quick else full)

    def pick_scenarios(self, full: tuple[str, ...], quick: tuple[str, ...]) -> tuple[str, ...]:
        return self.scenarios if self.scenarios is not None else (quick if self.quick else full)

    def pick_max_time(self, quick: float | None) -> float | None:
        return self.max_time_s if self.max_time_s is not None else (quick if self.quick else None)


@dataclass(frozen=True)
class Figure:
    """One figure of the report.

    Attributes:
        name: the ``--figure`` name.
        claim_id: R1..R5 (the paper's claims), R6 (the occlusion claim of issue 16).
        claim: the paper's claim, in a sentence.
        build: options -> the episodes it needs.
        envs: environments it can run in.
    """

    name: str
    claim_id: str
    claim: str
    build: Callable[[SweepOptions], list[EpisodeConfig]]
    envs: tuple[str, ...] = ("peekpass",)


#: Full grid of R1's scale factor k on the default ratio 1/(c1 c3): 10^-2 .. 10^2.
LANED_SCALES = tuple(float(k) for k in np.logspace(-2.0, 2.0, 9))
LANED_SCALES_QUICK = (0.01, 1.0, 100.0)
#: R2/R3 walker speeds 0..3.5 m/s in 0.25 steps (15 values).
LENGTH_SPEEDS = tuple(round(float(s), 2) for s in np.arange(0.0, 3.5 + 1e-9, 0.25))
LENGTH_SPEEDS_QUICK = (0.5, 1.5)
#: The paper's baselines (the R2/R3 verdicts compare peek with these).
PAPER_BASELINES = ("cadrl", "psmm", "hateb")
#: R2/R3 planners: peek, the blind arm (c3 = 0, a reference outside the verdicts), the baselines,
#: and ``distilled`` (peek's learned imitation, issue 21; outside the paper's verdicts).
LENGTH_PLANNERS = ("peek", "blind", *PAPER_BASELINES, "distilled")
#: R4's arms: peek on, peek off, and blind (c3 = 0) as the no-fear reference; ``distilled`` beside them.
SPEED_PLANNERS = ("peek", "nopeek", "blind", "distilled")
#: R5's planners: peek (the verdict) and blind (a contrast: what leaping without looking does).
DEMO_PLANNERS = ("peek", "blind")
LENGTH_SCENARIOS = ("hallway-25", "hallway-50", "hallway-100")
#: R4 walker speeds 0..2.5 m/s in 0.25 steps (11 values).
SPEED_SPEEDS = tuple(round(float(s), 2) for s in np.arange(0.0, 2.5 + 1e-9, 0.25))
SPEED_SPEEDS_QUICK = (0.25, 1.5)
DEMO_SCENARIOS = ("demo-follow", "demo-pass-slowing", "demo-oncoming")
#: The scenes with people who come out of unseen space (``sim.layouts.LAYOUTS``).
OCCLUSION_SCENARIOS = ("occluded-oncoming", "doorways", "crossing", "blind-corner")
#: The three arms of the planner (peek: fear of unseen space and credit for looking, the
#: visibility-aware rho; nopeek: fear only, the frontier rho; blind: no fear), then the
#: paper's baselines, and ``distilled`` (peek's learned imitation).
OCCLUSION_PLANNERS = ("peek", "nopeek", "blind", "cadrl", "psmm", "hateb", "distilled")
#: Walker speeds [m/s]: the slow walker's in ``occluded-oncoming``, the base speed of the
#: door walkers, crossers and corner walkers in the others (see sim/layouts.py).
OCCLUSION_SPEEDS = (0.5, 1.0, 1.5)
OCCLUSION_SPEEDS_QUICK = (0.5,)
#: The rear-end panic grid (issue 17): R2's hallways (R4's 50 m among them) with fast walkers.
REAR_SCENARIOS = LENGTH_SCENARIOS
REAR_SCENARIOS_QUICK = ("hallway-25",)
REAR_SPEEDS = (2.5, 3.0, 3.5)
REAR_SPEEDS_QUICK = (3.0,)
#: Rear models of the prediction compared in every cell (``planner.prediction.rear_yield``).
REAR_MODELS = ("none", "yield")
#: Walker behaviours: the ETH/UCY-fitted yielding walkers, and the stress arm that never yields.
REAR_WALKER_ARMS = ("yield", "blind")
#: Predictors of the rear grid (the quick grid: cv only, unless ``--predictors`` names more).
REAR_PREDICTORS = ("cv", "resmix")
REAR_PREDICTORS_QUICK = ("cv",)
#: First evaluation seed (docs/DESIGN.md §4: tune below 1000, evaluate from 1000 up).
EVAL_SEED_START = 1000
#: The forced-emergence scenes (``sim.emergence``) and the three arms of the planner run on them.
EMERGENCE_SCENARIOS = ("emerge-door", "emerge-cross", "emerge-bend", "emerge-shadow")
EMERGENCE_SCENARIOS_QUICK = ("emerge-door", "emerge-cross")
EMERGENCE_PLANNERS = ("peek", "nopeek", "blind")
#: Hold distances [m]: 31, from 0.5 to 8 in 0.25 m steps.
EMERGENCE_HOLDS = tuple(round(float(h), 2) for h in np.linspace(0.5, 8.0, 31))
EMERGENCE_HOLDS_QUICK = (2.0, 5.0)
#: The hidden-speed bound the walker speeds are set against [m/s] (``PlannerParams.human_top_speed_mps``).
EMERGENCE_BOUND_MPS = 1.5
#: Walker speeds as multiples of the bound: slower, at it, faster.
EMERGENCE_SPEED_FACTORS = (0.5, 1.0, 1.3)
EMERGENCE_SPEEDS = tuple(round(f * EMERGENCE_BOUND_MPS, 3) for f in EMERGENCE_SPEED_FACTORS)
EMERGENCE_SPEEDS_QUICK = (EMERGENCE_BOUND_MPS,)


#: Ways R1 can move the exploration ratio.
VARY_CHOICES = ("both", "c1", "c3")


def exploration_weights(scale: float, c1: float, c3: float, vary: str = "both") -> dict[str, float]:
    """Weights whose exploration ratio 1/(c1 c3) is ``scale`` times the default.

    With ``vary="both"`` the factor is split evenly between the two weights
    (each divided by sqrt(scale)), so neither the goal pull nor the
    unseen-space risk alone carries the whole change; ``"c1"`` or ``"c3"``
    divides that weight alone by the factor (the paper names the ratio, not
    which weight moves it).

    Raises: ValueError for another ``vary``.
    """
    if vary == "both":
        root = float(np.sqrt(scale))
        return {"c1": c1 / root, "c3": c3 / root}
    if vary == "c1":
        return {"c1": c1 / scale, "c3": c3}
    if vary == "c3":
        return {"c1": c1, "c3": c3 / scale}
    raise ValueError(f"vary must be one of {', '.join(VARY_CHOICES)}, got {vary!r}")


def _laned(opts: SweepOptions) -> list[EpisodeConfig]:
    scales = LANED_SCALES_QUICK if opts.quick else LANED_SCALES
    max_time = opts.pick_max_time(12.0)
    scenario = opts.pick_scenarios(("laned",), ("laned",))[0]
    peek = [
        EpisodeConfig.with_params(
            scenario, "peek", seed, exploration_weights(k, opts.c1, opts.c3, opts.vary), max_time_s=max_time, env=opts.env
        )
        for k in scales
        for seed in opts.seed_range(5)
    ]
    # The blind arm (c3 = 0: the ratio 1/(c1 c3) is infinite) at the default c1: a reference level.
    blind = [EpisodeConfig(scenario, "blind", seed, max_time_s=max_time, env=opts.env) for seed in opts.seed_range(5)]
    return peek + blind


def _length(opts: SweepOptions) -> list[EpisodeConfig]:
    scenarios = opts.pick_scenarios(LENGTH_SCENARIOS, ("hallway-25",))
    speeds = opts.pick_speeds(LENGTH_SPEEDS, LENGTH_SPEEDS_QUICK)
    max_time = opts.pick_max_time(25.0)
    return [
        EpisodeConfig(scenario, planner, seed, human_speed_mps=speed, max_time_s=max_time)
        for scenario in scenarios
        for planner in LENGTH_PLANNERS
        for speed in speeds
        for seed in opts.seed_range(5)
    ]


def _speed(opts: SweepOptions) -> list[EpisodeConfig]:
    scenarios = opts.pick_scenarios(("hallway-50",), ("hallway-25",))
    speeds = opts.pick_speeds(SPEED_SPEEDS, SPEED_SPEEDS_QUICK)
    max_time = opts.pick_max_time(25.0)
    return [
        EpisodeConfig(scenario, planner, seed, human_speed_mps=speed, max_time_s=max_time)
        for scenario in scenarios
        for planner in SPEED_PLANNERS
        for speed in speeds
        for seed in opts.seed_range(5)
    ]


def _demos(opts: SweepOptions) -> list[EpisodeConfig]:
    max_time = opts.pick_max_time(30.0)
    return [
        EpisodeConfig(scenario, planner, seed, max_time_s=max_time)
        for scenario in opts.pick_scenarios(DEMO_SCENARIOS, DEMO_SCENARIOS)
        for planner in DEMO_PLANNERS
        for seed in opts.seed_range(3)
    ]


def _occlusion(opts: SweepOptions) -> list[EpisodeConfig]:
    max_time = opts.pick_max_time(30.0)
    return [
        EpisodeConfig(scenario, planner, seed, human_speed_mps=speed, max_time_s=max_time)
        for scenario in opts.pick_scenarios(OCCLUSION_SCENARIOS, OCCLUSION_SCENARIOS)
        for planner in OCCLUSION_PLANNERS
        for speed in opts.pick_speeds(OCCLUSION_SPEEDS, OCCLUSION_SPEEDS_QUICK)
        for seed in opts.seed_range(10)
    ]


def _rear(opts: SweepOptions) -> list[EpisodeConfig]:
    predictors = opts.predictors or (REAR_PREDICTORS_QUICK if opts.quick else REAR_PREDICTORS)
    max_time = opts.pick_max_time(20.0)
    return [
        EpisodeConfig(
            scenario, "peek", seed, human_speed_mps=speed, max_time_s=max_time,
            predictor=None if predictor == "cv" else predictor, rear_model=rear_model, rear_walkers=walkers,
        )
        for walkers in REAR_WALKER_ARMS
        for scenario in opts.pick_scenarios(REAR_SCENARIOS, REAR_SCENARIOS_QUICK)
        for speed in opts.pick_speeds(REAR_SPEEDS, REAR_SPEEDS_QUICK)
        for predictor in predictors
        for rear_model in opts.rear_models or REAR_MODELS
        for seed in opts.seed_range(3)
    ]


def _emergence(opts: SweepOptions) -> list[EpisodeConfig]:
    max_time = opts.pick_max_time(20.0)
    holds = opts.holds if opts.holds is not None else (EMERGENCE_HOLDS_QUICK if opts.quick else EMERGENCE_HOLDS)
    return [
        EpisodeConfig(scenario, planner, seed, human_speed_mps=speed, max_time_s=max_time, hold_m=hold)
        for scenario in opts.pick_scenarios(EMERGENCE_SCENARIOS, EMERGENCE_SCENARIOS_QUICK)
        for planner in EMERGENCE_PLANNERS
        for speed in opts.pick_speeds(EMERGENCE_SPEEDS, EMERGENCE_SPEEDS_QUICK)
        for hold in holds
        for seed in opts.seed_range(2)
    ]


#: the missed-detection rates of the curves (0.1 is the evidence runs' default)
MISS_RATES = (0.0, 0.1, 0.2, 0.3, 0.4)
MISS_RATES_QUICK = (0.1, 0.4)
#: the perception figure (issue 33): the standard hallway and the occlusion scenes
PERCEPTION_SCENARIOS = ("hallway-50", *OCCLUSION_SCENARIOS)
PERCEPTION_SCENARIOS_QUICK = ("hallway-25", "occluded-oncoming")


def _perception(opts: SweepOptions) -> list[EpisodeConfig]:
    base = FaultParams() if opts.perception is None else parse_perception_spec(opts.perception).faults
    rates = opts.miss_rates if opts.miss_rates is not None else (MISS_RATES_QUICK if opts.quick else MISS_RATES)
    specs = [None] + [perception_spec(replace(base, miss_rate=m)) for m in rates]
    max_time = opts.pick_max_time(25.0)
    return [
        EpisodeConfig(scenario, "peek", seed, max_time_s=max_time, perception=spec)
        for scenario in opts.pick_scenarios(PERCEPTION_SCENARIOS, PERCEPTION_SCENARIOS_QUICK)
        for spec in specs
        for seed in opts.seed_range(10)
    ]


FIGURES: dict[str, Figure] = {
    fig.name: fig
    for fig in (
        Figure(
            "laned",
            "R1",
            "In laned traffic with the robot at 3 m/s, average speed against the exploration "
            "ratio 1/(c1 c3) is an inverted U: low with a wide spread at low exploration, a clear "
            "peak at intermediate values, and a decline at high exploration.",
            _laned,
            envs=("peekpass", "highway"),
        ),
        Figure(
            "length",
            "R2",
            "In unlaned hallways of 25, 50 and 100 m with walkers at 0-3.5 m/s, peek-and-pass "
            "reaches the goal sooner than CADRL, PSMM and HATEB: close at 25 m, clearly at 100 m.",
            _length,
        ),
        Figure(
            "social",
            "R3",
            "Over the same runs, peek-and-pass causes fewer human path changes than every "
            "baseline (HATEB comparable) and slightly more personal-space entries than HATEB.",
            _length,
        ),
        Figure(
            "speed",
            "R4",
            "On 50 m with walkers at 0-2.5 m/s, peek-on stays near top speed while walkers are "
            "slow and passes them; above about 1.25 m/s it follows instead, and faster walkers "
            "behind it cause rear-end-panic dodges. Peek-off is hesitant even at low speeds, "
            "drops sharply near 1.25 m/s, then improves by following faster walkers.",
            _speed,
        ),
        Figure(
            "demos",
            "R5",
            "With the hardware profile (1 m/s) the robot follows a walker at an acceptable "
            "distance, slows and then passes a walker who slows down unexpectedly, and postpones "
            "a pass while an unseen walker comes down the passing lane.",
            _demos,
        ),
        Figure(
            "occlusion",
            "R6",
            "Peeking buys safety at speed (issue 16, from the paper's central risk of unseen "
            "humans in the space needed to pass): with people coming out of unseen space, peek "
            "leaps blind far less often than the same planner without fear of unseen space "
            "(blind), at little cost in time, and is faster than fear without credit (nopeek).",
            _occlusion,
        ),
        Figure(
            "rear",
            "R4/R2 rear",
            "The paper's open problem (issue 17): fast humans behind the robot make it dodge needlessly "
            "(rear-end panic). Predicting them as humans behave behind a slower walker (rear model "
            "yield) removes at least 80 % of the panic dodges against rear model none, without a worse "
            "time to goal and without more collisions or personal-space entries, with walkers who "
            "yield and with walkers who never yield to the robot, per predictor.",
            _rear,
        ),
        Figure(
            "emergence",
            "issue 30",
            "Safe where it cannot see: a walker who never notices the robot steps out of unseen space "
            "(a door, a cross corridor's near corner, a bend, a slow walker's shadow) when the robot comes "
            "within a hold distance; with a fail-safe against people from unseen space, peek as shipped "
            "never touches a walker who keeps within the hidden-speed bound while the robot moves.",
            _emergence,
        ),
        Figure(
            "perception",
            "P33",
            "People from the robot's own lidar (issue 33): with the tracker at the default faults instead "
            "of the simulator's truth, peek keeps 0 at-fault contacts on hallway-50 and the occlusion scenes "
            "and its time to goal within 10 %; contacts and time against missed-detection rate 0-40 %.",
            _perception,
        ),
    )
}

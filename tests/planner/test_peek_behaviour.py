"""Behaviour of the peek-and-pass planner in the simulator (the paper's hallway and demo trials).

Sharma & How, "Look Before You Leap": behind a slow walker the robot peeks
into the space the walker hides and passes when it is clear; an unseen
walker coming down the passing lane makes it postpone the pass; a walker who
slows down is followed at a polite gap and then passed; standing walkers are
passed, and the collision term keeps the robot off people and walls whatever
the weights of the goal and unseen-risk terms. The demo scenarios place
their humans deterministically, so each "seed" also seeds the planner's own
sampling (predictions and hypothetical humans), which changes its choices.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest

from experiments.episode import run_episode
from planner.distilled.planner import make_distilled_planner
from planner.peek_pass import PeekPassPlanner, make_nopeek_planner, make_peek_planner
from planner.state import Maneuver
from sim.backend import SimBackend
from tests.marks import first_fast

SEEDS = (0, 1, 2)
#: The peek planner and the ``distilled`` planner that imitates it (issue 21): both must behave so.
PEEK_FAMILY = pytest.mark.parametrize("make", first_fast([make_peek_planner, make_distilled_planner], ids=["peek", "distilled"]))
#: Personal-space bubble of the metrics: body gap below this is an entry [m].
PERSONAL_SPACE_M = 0.5


@dataclass
class Trace:
    """Per-tick record of one episode."""

    metrics: dict[str, object]
    times: list[float] = field(default_factory=list)
    robot: list[np.ndarray] = field(default_factory=list)
    labels: list[Maneuver] = field(default_factory=list)
    humans: list[dict[int, np.ndarray]] = field(default_factory=list)
    gaps: list[dict[int, float]] = field(default_factory=list)

    def first(self, label: Maneuver) -> float | None:
        return next((t for t, lab in zip(self.times, self.labels, strict=True) if lab == label), None)

    def x_of(self, human_id: int) -> np.ndarray:
        return np.array([h[human_id][0] if human_id in h else np.nan for h in self.humans])


def drive(scenario: str, planner: PeekPassPlanner, seed: int) -> tuple[Trace, dict[str, int]]:
    """Run ``planner`` through ``scenario`` at 10 Hz; returns the trace and the ids of placed humans by role."""
    backend = SimBackend(scenario, seed=seed)
    planner.reset()
    placed = backend.scenario.placed
    start = backend.humans_W
    roles = {}
    for spec in placed:
        k = int(np.argmin(np.hypot(start[:, 0] - spec.x_m, start[:, 1] - spec.y_m)))
        roles[spec.role] = int(backend.human_ids[k])
    trace = Trace(metrics={})
    radius = backend.profile.radius_m
    with backend:
        while not backend.done:
            obs = backend.observe()
            result = planner.plan(obs)
            backend.send(result.command)
            backend.advance(0.1)
            here = np.array([backend.robot_state.x_m, backend.robot_state.y_m])
            ids = [int(i) for i in backend.human_ids]
            pos = backend.humans_W
            trace.times.append(obs.time_s)
            trace.robot.append(here)
            trace.labels.append(result.maneuver)
            trace.humans.append({i: pos[k].copy() for k, i in enumerate(ids)})
            gap = np.hypot(*(pos - here).T) - backend.human_radii_m - radius
            trace.gaps.append({i: float(gap[k]) for k, i in enumerate(ids)})
        trace.metrics = dict(backend.metrics())
    return trace, roles


@PEEK_FAMILY
def test_overtake_peeks_then_passes_a_slow_walker_faster_than_peek_off(make: Any) -> None:
    """Looking pays: peek passes sooner than peek-off in every seed.

    With the fail-safe (both arms), the pass itself is capped: beside the walker the robot
    must keep a stop ahead of anyone who may walk in the walker's shadow, so the lead
    looking gives narrows (measured: peek 12.65/13.15/13.2 s, peek-off 13.75/14.0/14.15 s
    in seeds 0-2; without the fail-safe the margin was at least 0.5 s and 10 %).
    """
    walker = 0.5
    times_on, times_off = [], []
    for seed in SEEDS:
        peek, roles = drive("overtake", make(seed=seed), seed)
        m = peek.metrics
        assert m["outcome"] == "success"
        assert m["collisions_human"] == 0 and m["collisions_wall"] == 0
        assert float(m["avg_speed"]) >= 2.0 * walker  # type: ignore[arg-type]
        lead_x = peek.x_of(roles["lead"])
        robot_x = np.array([r[0] for r in peek.robot])
        ahead = np.flatnonzero(robot_x > lead_x)
        assert ahead.size, "the robot never got past the walker"
        t_peek = peek.first(Maneuver.PEEK)
        assert t_peek is not None and t_peek < peek.times[ahead[0]], "no peek before the pass"
        assert Maneuver.PASS in peek.labels
        times_on.append(float(m["time_to_goal_s"]))  # type: ignore[arg-type]

        nopeek, _ = drive("overtake", make_nopeek_planner(seed=seed), seed)
        assert nopeek.metrics["collisions_human"] == 0
        t_off = nopeek.metrics["time_to_goal_s"]
        times_off.append(np.inf if t_off is None else float(t_off))  # type: ignore[arg-type]
    # Peek-off is hesitant: slower in every seed than any peek seed, and slower on average
    # by at least 5 %.
    assert min(times_off) > max(times_on), (times_on, times_off)
    assert np.mean(times_off) >= 1.05 * np.mean(times_on), (times_on, times_off)


@pytest.mark.parametrize(
    ("seed", "make"),
    first_fast([(seed, make_peek_planner) for seed in SEEDS], ids=[f"{seed}-peek" for seed in SEEDS])
    + first_fast([(seed, make_distilled_planner) for seed in SEEDS], ids=[f"{seed}-distilled" for seed in SEEDS]),
)
def test_demo_oncoming_postpones_the_pass_until_the_unseen_walker_has_gone_by(seed: int, make: Any) -> None:
    """The robot peeks before the oncoming walker has gone by and does not pass the slow one until then.

    With the fail-safe the pass may not come at all: on the hardware profile (1 m/s,
    braking 1 m/s^2) beside the 0.4 m/s walker the robot may go only as fast as it can
    stop before anyone hidden in that walker's shadow could reach it (about 0.6 m/s), and
    when the oncoming walker goes by, someone in its shadow makes it stop; it then reaches
    the goal behind the slow walker. Passing it at speed was unsafe under that test.
    """
    trace, roles = drive("demo-oncoming", make(seed=seed), seed)
    m = trace.metrics
    assert m["outcome"] == "success"
    assert m["collisions_human"] == 0 and m["collisions_wall"] == 0
    oncoming = roles["oncoming"]
    assert min(g[oncoming] for g in trace.gaps if oncoming in g) >= PERSONAL_SPACE_M
    robot_x = np.array([r[0] for r in trace.robot])
    lead_x, oncoming_x = trace.x_of(roles["lead"]), trace.x_of(oncoming)
    passed = np.flatnonzero(robot_x > lead_x + 0.5)
    t_peek = trace.first(Maneuver.PEEK)
    crossed = np.flatnonzero(~(oncoming_x > robot_x))  # the oncoming walker is level or behind (or gone)
    assert t_peek is not None and t_peek < trace.times[crossed[0]], "no peek before the oncoming walker went by"
    assert passed.size == 0 or passed[0] > crossed[0], "passed before the oncoming walker had gone by"


@pytest.mark.parametrize("seed", first_fast(SEEDS))
def test_demo_pass_slowing_follows_out_of_personal_space_then_passes(seed: int) -> None:
    trace, roles = drive("demo-pass-slowing", make_peek_planner(seed=seed), seed)
    m = trace.metrics
    assert m["outcome"] == "success"
    assert m["collisions_human"] == 0 and m["collisions_wall"] == 0
    lead = roles["lead"]
    times = np.array(trace.times)
    robot_x = np.array([r[0] for r in trace.robot])
    lead_x = trace.x_of(lead)
    slow_at = 6.0  # the scenario's walker slows down here
    following = times < slow_at
    assert np.all(robot_x[following] < lead_x[following]), "passed before the walker slowed"
    assert min(g[lead] for g, f in zip(trace.gaps, following, strict=True) if f) >= PERSONAL_SPACE_M
    # Following: in line (FOLLOW) or, with credit for looking, at the walker's side where the
    # sensors see past them (PEEK, and MERGE back in line behind them); behind them throughout
    # (asserted above), so never a pass before the slow-down (docs/PLANNER.md).
    before = set(trace.labels[: int(following.sum())])
    assert before & {Maneuver.FOLLOW, Maneuver.PEEK}, before
    assert Maneuver.PASS not in before, before
    passed = np.flatnonzero(robot_x > lead_x + 0.5)
    assert passed.size and times[passed[0]] > slow_at


@pytest.mark.parametrize("seed", first_fast(SEEDS))
def test_demo_follow_follows_in_a_two_way_crowd_without_collisions(seed: int) -> None:
    trace, _ = drive("demo-follow", make_peek_planner(seed=seed), seed)
    m = trace.metrics
    assert m["collisions_human"] == 0 and m["collisions_wall"] == 0
    assert m["outcome"] == "success"
    assert Maneuver.FOLLOW in trace.labels


@pytest.mark.parametrize("change", [{"eps_peek": 1.0}, {"alpha_peek": 1.0}, {"alpha_peek": 0.02}])
def test_changing_alpha_or_eps_mid_episode_changes_the_next_plan(change: dict[str, float]) -> None:
    """A live change of the risk parameters scores the very next plan.

    Without the fail-safe: with it the robot starts slowly (the walkers just seen stay
    sources for ``failsafe_emerged_hold_s``), and at tick 5 no admissible candidate carries
    unseen risk for the change to act on.
    """
    backend = SimBackend("overtake", seed=0)
    steady, changed = make_peek_planner(failsafe=0), make_peek_planner(failsafe=0)
    chosen_differs = []
    with backend:
        for tick in range(10):
            obs = backend.observe()
            a, b = steady.plan(obs), changed.plan(obs)
            assert a.chosen is not None and b.chosen is not None
            if tick < 5:
                np.testing.assert_array_equal(a.chosen.states, b.chosen.states)
            else:
                chosen_differs.append(not np.array_equal(a.chosen.states, b.chosen.states))
            if tick == 5:
                # The very next plan is scored with the new risk parameters ...
                assert a.chosen.terms["rho"] > 0.0  # the unseen risk binds here
                assert b.extras["cvar_peek"] != a.extras["cvar_peek"] or b.chosen.terms["rho"] != a.chosen.terms["rho"]
            if tick == 4:
                changed.set_params(changed.params.with_changes(change))
            backend.send(a.command)
            backend.advance(0.1)
    # ... and the choice changes within the next half second of the same scene.
    assert any(chosen_differs), chosen_differs


# -- getting past standing walkers and staying off people and walls whatever the weights --
# Each reproduces a failure the experiment sweeps once found (docs/PLANNER.md, "Deviations"),
# over the seeds given; the scenario seed also draws the crowd.


@pytest.mark.parametrize(("scenario", "seed"), first_fast([("hallway-25", 0), ("hallway-25", 2), ("hallway-50", 0), ("hallway-50", 1)]))
def test_passes_standing_walkers(scenario: str, seed: int) -> None:
    """Gets past standing walkers, moving rather than edging.

    Each standing walker may hide another person right behind them (their shadow holds a
    body), so with the fail-safe the robot passes close to one only as fast as it can stop
    before that person could step out: about 0.2-0.5 m/s within half a metre, and it crawls
    through gaps between two of them. The average over the hallway fell from at least 1 m/s
    to 0.61-0.78 m/s (measured), and hallway-50 seed 1 needs 60.1 s (over the old 60 s limit).
    """
    # hallway-25 seed 1 is left out: there two standing humans and the walls leave no
    # gap wider than 0.77 m for the 0.6 m robot, and no planner of the project gets through.
    m = run_episode(scenario, make_peek_planner(), seed=seed, human_speed=0.0, max_time_s=90).metrics
    assert m["outcome"] == "success", m["outcome"]
    assert m["collisions_human"] == 0 and m["collisions_wall"] == 0
    # Moving, not edging: at least 0.5 m/s on average over the hallway.
    assert float(m["avg_speed"]) >= 0.5, m["avg_speed"]


@pytest.mark.parametrize("seed", first_fast([0, 1, 2]))
def test_low_exploration_ratio_in_laned_traffic_does_not_hit_the_walker_ahead(seed: int) -> None:
    # The R1 sweep's lowest ratio 1 / (c1 c3): c1 and c3 both ten times the defaults'
    # square-root split (c1 = 10, c3 = 2000). The goal term then outweighs c2 p_coll.
    planner = make_peek_planner(c1=10.0, c3=2000.0)
    m = run_episode("laned", planner, seed=seed, max_time_s=40).metrics
    assert m["collisions_human"] == 0, m
    assert m["collisions_wall"] == 0, m


def test_no_wall_contact_in_hallway_50_with_walkers() -> None:
    m = run_episode("hallway-50", make_peek_planner(), seed=0, human_speed=1.0, max_time_s=60).metrics
    assert m["collisions_wall"] == 0 and m["collisions_human"] == 0
    assert m["outcome"] == "success"

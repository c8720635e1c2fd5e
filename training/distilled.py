"""``peekpass train-distilled``: DAgger imitation of the peek planner (the ``distilled`` planner's policy).

Sharma & How ("Look Before You Leap", §VI) propose a learned imitation of
peek-and-pass to make it fast. The policy (``planner.distilled.policy``) is
trained with DAgger (Ross, Gordon & Bagnell, AISTATS 2011):

1. iteration 0 rolls out the expert (``peek``) itself; iteration ``i`` rolls out
   the mixture ``beta_i * expert + (1 - beta_i) * learner`` tick by tick, with
   ``beta_i = beta0 * beta_decay ** i`` (``beta_0 = 1``);
2. every visited state is labelled with the expert's choice on it: the class of
   the first primitive peek executes there, and peek's maneuver label;
3. the labelled states join one aggregate data set and the network is retrained
   on all of it (warm start), cross-entropy on the action plus
   ``label_weight`` times cross-entropy on the label, with the rare labels
   (PEEK, PASS, MERGE) weighted up by inverse square-root frequency.

Before each retraining the current learner is scored on the states it just
visited (the on-policy imitation accuracy DAgger improves); the per-iteration
record goes into a JSON beside the weights and, with ``--plot``, a figure.

Episodes draw a scenario from every one of ``sim.scenarios.SCENARIOS`` (the
hidden-human ones included), a walker speed and a seed below 1000 (the tuning
range); the guard's caps are the ``CAP_QUANTILE`` quantile of each risk term
of peek's own chosen candidates over all labelled ticks. One CPU thread, seeded.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from experiments.errors import UsageError
from planner.distilled.planner import DistilledPlanner, plan_class
from planner.distilled.policy import (
    FEATURE_SIZE,
    LABELS,
    WEIGHTS_PATH,
    DistilledPolicy,
    GuardCaps,
    PolicyMemory,
    class_count,
    features,
)
from planner.peek_pass import PeekPassPlanner, make_peek_planner
from planner.state import Maneuver
from sim.backend import SimBackend
from sim.scenarios import SCENARIOS, make_scenario

#: Quantile of peek's own chosen risk values that caps the distilled choice. At 0.99 the
#: guard let the policy drift close to the oncoming walker of ``demo-oncoming`` (tuning seed 0):
#: peek's chosen contact CVaR is 0 on about 96 % of ticks, so 0.95 makes any contact risk refuse.
CAP_QUANTILE = 0.95
#: Walker speeds drawn for the scenarios that take one [m/s] (R2's range, 0 to 3.5 in 0.25 steps).
WALKER_SPEEDS_MPS = tuple(0.25 * k for k in range(15))
#: Training seeds stay below this (seeds from 1000 up are for evaluation only).
TUNING_SEED_LIMIT = 1000


@dataclass(frozen=True)
class DaggerConfig:
    """The DAgger recipe.

    Attributes:
        iterations: DAgger iterations (iteration 0 is the expert's own rollouts).
        episodes_per_iteration: episodes rolled out per iteration.
        seed: seed of the episode draws, the mixture and the network.
        episode_time_s: simulated time limit of a training episode [s].
        beta0: expert share of the mixture at iteration 1 (iteration 0 is 1).
        beta_decay: factor on the expert share per later iteration.
        epochs: passes over the aggregate data after each iteration.
        hidden: width of the two hidden layers.
        lr: Adam learning rate.
        batch_size: examples per step.
        label_weight: weight of the auxiliary label loss.
        scenarios: scenarios drawn from (default: all).
        heavy: scenarios drawn ``heavy_weight`` times as often as the rest (where the first
            policy agreed least with peek on tuning seeds: the hallways, the hidden-human ones).
        heavy_weight: draw weight of ``heavy`` (1: uniform over ``scenarios``).
    """

    iterations: int = 8
    episodes_per_iteration: int = 40
    seed: int = 0
    episode_time_s: float = 25.0
    beta0: float = 0.5
    beta_decay: float = 0.5
    epochs: int = 12
    hidden: int = 192
    lr: float = 1e-3
    batch_size: int = 256
    label_weight: float = 0.5
    scenarios: tuple[str, ...] = field(default=SCENARIOS)
    heavy: tuple[str, ...] = ("hallway-25", "hallway-50", "occluded-oncoming", "blind-corner", "demo-oncoming")
    heavy_weight: float = 2.0


@dataclass
class Dataset:
    """Aggregated labelled states.

    Attributes:
        x: feature rows ``(n, FEATURE_SIZE)``.
        action: expert first-primitive class per row.
        label: expert label index (``LABELS``) per row.
        risk: expert chosen-candidate risk terms per row, ``(n, 4)`` in ``GuardCaps`` field order.
        scenario: scenario name per row.
    """

    x: list[np.ndarray] = field(default_factory=list)
    action: list[int] = field(default_factory=list)
    label: list[int] = field(default_factory=list)
    risk: list[list[float]] = field(default_factory=list)
    scenario: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.action)


class PolicyNet(nn.Module):
    """Two hidden ReLU layers, an action head and an auxiliary label head."""

    def __init__(self, classes: int, hidden: int) -> None:
        super().__init__()
        self.body = nn.Sequential(nn.Linear(FEATURE_SIZE, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU())
        self.action = nn.Linear(hidden, classes)
        self.label = nn.Linear(hidden, len(LABELS))

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.body(x)
        return self.action(h), self.label(h)


def _export(net: PolicyNet, mean: np.ndarray, scale: np.ndarray, caps: GuardCaps) -> DistilledPolicy:
    """The numpy policy of ``net`` (weights transposed to ``(in, out)``)."""

    def pair(layer: nn.Linear) -> tuple[np.ndarray, np.ndarray]:
        return layer.weight.detach().numpy().T.copy(), layer.bias.detach().numpy().copy()

    linears = [m for m in net.body if isinstance(m, nn.Linear)]
    return DistilledPolicy(
        layers=tuple(pair(m) for m in linears),
        action_head=pair(net.action),
        label_head=pair(net.label),
        mean=mean.astype(np.float32),
        scale=scale.astype(np.float32),
        caps=caps,
    )


def _caps(data: Dataset, quantile: float = CAP_QUANTILE) -> GuardCaps:
    risk = np.asarray(data.risk, dtype=float).reshape(-1, 4)
    names = list(GuardCaps.__dataclass_fields__)
    return GuardCaps(**{n: float(np.quantile(risk[:, i], quantile)) for i, n in enumerate(names)})


def calibrate_caps(
    weights: Path, episodes: int, seed: int, quantile: float = CAP_QUANTILE, episode_time_s: float = 25.0,
    progress: bool = True,
) -> GuardCaps:
    """Set the caps of the policy in ``weights`` anew from ``episodes`` expert episodes (seeds < 1000).

    The episodes are drawn as DAgger draws them (every scenario, walker speeds, tuning seeds),
    with the expert driving; the file is rewritten with the new caps, the network untouched.
    """
    cfg = DaggerConfig(seed=seed, episode_time_s=episode_time_s)
    rng = np.random.default_rng([seed, 7])
    expert = make_peek_planner()
    data = Dataset()
    for _ in tqdm(range(episodes), desc="calibrate caps", unit="episode", disable=not progress):
        scenario, ep_seed, speed = _draw_episode(rng, cfg)
        rollout_episode(scenario, ep_seed, speed, expert, None, 1.0, rng, cfg.episode_time_s, data)
    caps = _caps(data, quantile)
    policy = DistilledPolicy.load(weights)
    dataclasses.replace(policy, caps=caps).save(weights)
    record = weights.with_suffix(".json")
    if record.exists():
        meta = json.loads(record.read_text())
        meta["caps"] = dataclasses.asdict(caps)
        meta["cap_quantile"] = quantile
        meta["caps_calibration"] = {"episodes": episodes, "seed": seed, "states": len(data)}
        record.write_text(json.dumps(meta, indent=2) + "\n")
    return caps


def _draw_episode(rng: np.random.Generator, cfg: DaggerConfig) -> tuple[str, int, float | None]:
    weights = np.array([cfg.heavy_weight if name in cfg.heavy else 1.0 for name in cfg.scenarios])
    scenario = cfg.scenarios[int(rng.choice(len(cfg.scenarios), p=weights / weights.sum()))]
    seed = int(rng.integers(TUNING_SEED_LIMIT))
    speed: float | None = None
    if not scenario.startswith("demo-") and rng.random() < 0.8:
        speed = float(WALKER_SPEEDS_MPS[int(rng.integers(len(WALKER_SPEEDS_MPS)))])
    return scenario, seed, speed


def rollout_episode(
    scenario: str,
    seed: int,
    speed: float | None,
    expert: PeekPassPlanner,
    learner: DistilledPlanner | None,
    beta: float,
    rng: np.random.Generator,
    episode_time_s: float,
    data: Dataset,
) -> tuple[int, int]:
    """Roll out the beta-mixture in one episode; label every visited state with the expert into ``data``.

    Returns:
        ``(ticks, learner_agreements)``: labelled ticks and how many of them the learner's
        unguarded choice matched the expert's class (0 without a learner).
    """
    sc = dataclasses.replace(make_scenario(scenario, seed=seed, human_speed=speed), max_time_s=episode_time_s)
    backend = SimBackend(sc)
    expert.reset()
    if learner is not None:
        learner.reset()
    params = expert.params
    ticks = agree = 0
    last_class: int | None = None
    last_label: Maneuver | None = None
    with backend:
        while not backend.done:
            obs = backend.observe()
            # The expert's labeller defines the label of this tick's plan; the policy reads the state
            # it starts from, and the class executed last tick (the expert's or the learner's).
            target, phase, max_sep = expert._labeler.memory
            memory = PolicyMemory(last_class, last_label, phase, max_sep, target)
            plan = expert.plan(obs)
            command = plan.command
            executed: int | None = None
            if plan.chosen is not None and obs.goal_W is not None:
                v_max = float(min(params.v_max_mps or np.inf, obs.v_max_mps))
                action = plan_class(params, v_max, obs.robot, plan.chosen.states)
                executed = action
                data.x.append(features(obs, params, memory))
                data.action.append(action)
                data.label.append(LABELS.index(Maneuver(plan.maneuver)))
                data.risk.append([float(plan.extras.get(n, 0.0)) for n in GuardCaps.__dataclass_fields__])
                data.scenario.append(scenario)
                ticks += 1
                if learner is not None:
                    learner.memory = memory
                    mine = learner.plan(obs)
                    choice = int(mine.extras.get("distilled_class", -1.0))
                    agree += int(choice == action)
                    if rng.random() >= beta:
                        command = mine.command
                        executed = choice
            last_class, last_label = executed, Maneuver(plan.maneuver)
            backend.send(command)
            backend.advance(0.1)
    return ticks, agree


def _fit(
    net: PolicyNet, data: Dataset, mean: np.ndarray, scale: np.ndarray, cfg: DaggerConfig, gen: torch.Generator
) -> tuple[float, float]:
    """Train ``net`` on all of ``data``; returns the final epoch's action and label accuracy on it."""
    x = torch.from_numpy((np.stack(data.x) - mean) / scale).float()
    a = torch.tensor(data.action, dtype=torch.long)
    lab = torch.tensor(data.label, dtype=torch.long)
    counts = np.bincount(np.asarray(data.label), minlength=len(LABELS)).astype(float)
    per_label = np.where(counts > 0, 1.0 / np.sqrt(np.maximum(counts, 1.0)), 0.0)
    per_label /= max(float(per_label[np.asarray(data.label)].mean()), 1e-12)
    w = torch.from_numpy(per_label[np.asarray(data.label)]).float()
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    ce = nn.CrossEntropyLoss(reduction="none")
    n = x.shape[0]
    for _ in range(cfg.epochs):
        perm = torch.randperm(n, generator=gen)
        for start in range(0, n, cfg.batch_size):
            idx = perm[start : start + cfg.batch_size]
            out_a, out_l = net(x[idx])
            loss = (w[idx] * (ce(out_a, a[idx]) + cfg.label_weight * ce(out_l, lab[idx]))).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
    with torch.no_grad():
        out_a, out_l = net(x)
        return float((out_a.argmax(1) == a).float().mean()), float((out_l.argmax(1) == lab).float().mean())


def train_distilled(cfg: DaggerConfig, out: Path, plot: Path | None = None, progress: bool = True) -> dict[str, Any]:
    """Run DAgger, write the weights to ``out`` and the per-iteration record beside them (``.json``).

    Returns:
        The record: config, per-iteration accuracies and counts, caps, wall time.
    """
    torch.set_num_threads(1)
    torch.manual_seed(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    expert = make_peek_planner()
    classes = class_count(expert.params)
    net = PolicyNet(classes, cfg.hidden)
    data = Dataset()
    learner: DistilledPlanner | None = None
    history: list[dict[str, Any]] = []
    mean = np.zeros(FEATURE_SIZE)
    scale = np.ones(FEATURE_SIZE)
    caps = GuardCaps(1.0, 1.0, 1.0, 1.0)
    start = time.perf_counter()
    bar = tqdm(total=cfg.iterations * cfg.episodes_per_iteration, desc="train-distilled", unit="episode", disable=not progress)
    for it in range(cfg.iterations):
        beta = 1.0 if it == 0 else cfg.beta0 * cfg.beta_decay ** (it - 1)
        before = len(data)
        visited = agreed = 0
        by_scenario: dict[str, list[int]] = {}
        for _ in range(cfg.episodes_per_iteration):
            scenario, seed, speed = _draw_episode(rng, cfg)
            ticks, agree = rollout_episode(
                scenario, seed, speed, expert, learner, beta, rng, cfg.episode_time_s, data
            )
            visited += ticks
            agreed += agree
            counts = by_scenario.setdefault(scenario, [0, 0])
            counts[0] += ticks
            counts[1] += agree
            bar.update(1)
            bar.set_postfix(iteration=it, states=len(data))
        stacked = np.stack(data.x)
        mean = stacked.mean(axis=0)
        scale = stacked.std(axis=0) + 1e-3
        caps = _caps(data)
        train_acc, train_label_acc = _fit(net, data, mean, scale, cfg, gen)
        policy = _export(net, mean, scale, caps)
        learner = DistilledPlanner(policy, expert.params, guard=False)
        record = {
            "iteration": it,
            "beta": beta,
            "new_states": len(data) - before,
            "states": len(data),
            # The previous iteration's learner on the states this iteration's mixture visited.
            "on_policy_action_accuracy": (agreed / visited) if it > 0 and visited else None,
            "on_policy_by_scenario": (
                {k: round(v[1] / v[0], 3) for k, v in sorted(by_scenario.items()) if v[0]} if it > 0 else None
            ),
            "train_action_accuracy": train_acc,
            "train_label_accuracy": train_label_acc,
        }
        history.append(record)
    bar.close()
    assert learner is not None
    learner.policy.save(out)
    meta: dict[str, Any] = {
        "config": {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(cfg).items()},
        "classes": classes,
        "feature_size": FEATURE_SIZE,
        "caps": dataclasses.asdict(caps),
        "cap_quantile": CAP_QUANTILE,
        "iterations": history,
        "wall_s": round(time.perf_counter() - start, 1),
        "torch": torch.__version__,
    }
    out.with_suffix(".json").write_text(json.dumps(meta, indent=2) + "\n")
    if plot is not None:
        plot_history(history, plot)
    return meta


def plot_history(history: list[dict[str, Any]], path: Path) -> None:
    """Imitation accuracy against DAgger iteration (matplotlib, Agg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    its = [r["iteration"] for r in history]
    fig, ax = plt.subplots(figsize=(5.5, 3.5))
    ax.plot(its, [r["train_action_accuracy"] for r in history], "o-", label="first primitive, aggregate data")
    ax.plot(its, [r["train_label_accuracy"] for r in history], "s-", label="maneuver label, aggregate data")
    on = [(r["iteration"], r["on_policy_action_accuracy"]) for r in history if r["on_policy_action_accuracy"] is not None]
    if on:
        ax.plot([i for i, _ in on], [v for _, v in on], "^-", label="first primitive, learner's own states")
    ax.set_xlabel("DAgger iteration")
    ax.set_ylabel("agreement with peek")
    ax.set_ylim(0.0, 1.0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def cli_train(args: argparse.Namespace) -> int:
    """``peekpass train-distilled [--iterations N] [--episodes N] [--seed S] [--out PATH] [--plot PATH]``.

    ``--calibrate-caps N`` instead keeps the network in ``--out`` and sets its guard caps from N
    expert episodes on tuning seeds (``calibrate_caps``).
    """
    cfg = DaggerConfig(seed=int(args.seed))
    if args.iterations is not None:
        cfg = dataclasses.replace(cfg, iterations=int(args.iterations))
    if args.episodes is not None:
        cfg = dataclasses.replace(cfg, episodes_per_iteration=int(args.episodes))
    if args.episode_time is not None:
        cfg = dataclasses.replace(cfg, episode_time_s=float(args.episode_time))
    if args.epochs is not None:
        cfg = dataclasses.replace(cfg, epochs=int(args.epochs))
    if cfg.iterations < 1 or cfg.episodes_per_iteration < 1 or cfg.epochs < 1 or not cfg.episode_time_s > 0:
        raise UsageError("--iterations, --episodes and --epochs must be >= 1 and --episode-time > 0")
    out = Path(args.out) if args.out else WEIGHTS_PATH
    if args.calibrate_caps is not None:
        caps = calibrate_caps(out, int(args.calibrate_caps), cfg.seed, progress=not getattr(args, "quiet", False))
        print(f"rewrote the caps of {out} (quantile {CAP_QUANTILE} of peek's own choices): {dataclasses.asdict(caps)}")
        return 0
    meta = train_distilled(cfg, out, Path(args.plot) if args.plot else None, progress=not getattr(args, "quiet", False))
    print(f"wrote {out} and {out.with_suffix('.json')}")
    for record in meta["iterations"]:
        print("  " + json.dumps(record))
    print(f"  caps: {meta['caps']}  wall_s: {meta['wall_s']}")
    return 0

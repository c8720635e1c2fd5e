"""``peekpass train-baseline cadrl``: train CADRL's value network in peekpass's simulator.

The recipe of Chen et al. 2017 ("Decentralized non-communicating multiagent
collision avoidance with deep reinforcement learning", Algorithm 1):

1. **Imitation.** Episodes of a reference policy (peekpass's PSMM baseline)
   in random hallway trials give joint states labelled with the discounted
   time the policy then took to reach each state's goal,
   ``y = gamma^(t_g * v_pref)``; the network is fitted to them (MSE).
2. **Reinforcement learning.** Value iteration with experience replay:
   episodes run the CADRL planner itself, epsilon-greedy (epsilon decaying
   from 0.5 to 0.1), each visited joint state gets the target
   ``r + gamma^(dt * v_pref) * V'(s')`` from a target network ``V'``
   (``r``: the paper's reward; collisions and reaching the goal end the
   chain), the targets join a replay memory that starts with the imitation
   data, random minibatches from it train ``V``, and ``V'`` is copied from
   ``V`` every few episodes.

The goal of a joint state is the route carrot the planner uses (see
``planner.baselines.cadrl``); a multi-human state's target trains the pair
with the lowest value, the one that decides the minimum. Everything runs on
one CPU thread and is seeded; a tqdm bar shows progress.
"""

from __future__ import annotations

import argparse
import datetime as dt
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from experiments.errors import UsageError
from planner.baselines.cadrl import CadrlPlanner
from planner.baselines.cadrl_state import (
    COLLISION_REWARD,
    DISCOMFORT_DIST_M,
    GOAL_REWARD,
    pad_humans,
    pair_features,
)
from planner.baselines.cadrl_value import (
    DEFAULT_WEIGHTS,
    NumpyValue,
    ValueNetwork,
    save_weights,
)
from planner.baselines.common import RouteLine, nearest_tracks
from planner.baselines.psmm import PsmmPlanner
from planner.state import Observation, Planner
from sim.backend import SimBackend

DEFAULT_RL_EPISODES = 150


@dataclass(frozen=True)
class TrainConfig:
    """The training recipe.

    Attributes:
        seed: seed of the trials, the network and the exploration.
        imitation_episodes: reference-policy episodes.
        rl_episodes: reinforcement-learning episodes.
        imitation_epochs: passes over the imitation data.
        batch: minibatch size.
        lr: Adam learning rate.
        steps_per_episode: minibatches trained after each RL episode.
        target_every: episodes between target-network copies.
        replay_size: replay memory capacity (joint states).
        episode_time_s: simulated time limit of a training episode [s].
        dt_s: control period [s].
    """

    seed: int = 0
    imitation_episodes: int = 40
    rl_episodes: int = DEFAULT_RL_EPISODES
    imitation_epochs: int = 30
    batch: int = 256
    lr: float = 1e-3
    steps_per_episode: int = 40
    target_every: int = 5
    replay_size: int = 60_000
    episode_time_s: float = 25.0
    dt_s: float = 0.1


@dataclass
class _Tick:
    obs: Observation
    carrot_W: np.ndarray


def _trial(rng: np.random.Generator, seed: int) -> SimBackend:
    """A random hallway-25 trial (human speed 0-2.5 m/s, 0-3 humans per 10 m)."""
    speed = float(rng.choice(np.arange(0.0, 2.51, 0.25)))
    density = float(rng.choice([0.0, 1.0, 2.0, 3.0]))
    return SimBackend("hallway-25", seed=seed, human_speed=speed, density=density)


def _state_features(obs: Observation, carrot: np.ndarray, max_humans: int) -> np.ndarray:
    """Joint states ``(H, F)`` of the robot now against its nearest humans (goal: ``carrot``)."""
    r = obs.robot
    tracks = nearest_tracks(obs, max_humans)
    hxy = np.array([t.position_W for t in tracks]).reshape(-1, 2)
    hvel = np.array([t.velocity_W for t in tracks]).reshape(-1, 2)
    hr = np.array([t.radius_m for t in tracks])
    hxy, hvel, hr = pad_humans(r.position_W, hxy, hvel, hr, carrot)
    vel = np.array([[r.v_mps * np.cos(r.theta_rad), r.v_mps * np.sin(r.theta_rad)]])
    feats = pair_features(
        r.position_W[None, :], vel, np.array([r.theta_rad]), carrot, obs.v_max_mps, obs.robot_radius_m, hxy, hvel, hr
    )
    return np.asarray(feats[0])


def _min_gap(obs: Observation) -> float:
    gaps = [
        float(np.linalg.norm(t.position_W - obs.robot.position_W)) - t.radius_m - obs.robot_radius_m
        for t in obs.tracks
    ]
    return min(gaps) if gaps else np.inf


def _run(backend: SimBackend, planner: Planner, cfg: TrainConfig, lookahead_m: float) -> tuple[list[_Tick], SimBackend]:
    """Drive one episode; returns every tick's observation and route carrot."""
    route = RouteLine()
    planner.reset()
    ticks: list[_Tick] = []
    with backend:
        while not backend.done and backend.time_s < cfg.episode_time_s:
            obs = backend.observe()
            ticks.append(_Tick(obs, route.carrot(obs, lookahead_m)))
            backend.send(planner.plan(obs).command)
            backend.advance(cfg.dt_s)
        if not backend.done:
            ticks.append(_Tick(backend.observe(), ticks[-1].carrot_W if ticks else np.zeros(2)))
    return ticks, backend


def _imitation_labels(
    ticks: list[_Tick], gamma: float, max_humans: int
) -> tuple[list[np.ndarray], list[float]]:
    """Pair joint states and ``gamma^(t_g v_pref)`` labels from a reference episode.

    ``t_g`` is the time until the robot first comes within 0.3 m of the
    state's carrot or passes it along the route; states whose carrot the
    episode never reached are left out. The label goes to the nearest human's pair.
    """
    xs: list[np.ndarray] = []
    ys: list[float] = []
    pos = np.array([t.obs.robot.position_W for t in ticks])
    times = np.array([t.obs.time_s for t in ticks])
    for i, tick in enumerate(ticks):
        carrot = tick.carrot_W
        start = pos[i]
        to = carrot - start
        dist = float(np.linalg.norm(to))
        if dist < 1e-6:
            continue
        progress = (pos[i:] - start) @ (to / dist)
        near = np.linalg.norm(pos[i:] - carrot, axis=1) < 0.3
        hit = np.flatnonzero(near | (progress >= dist))
        if len(hit) == 0:
            continue
        t_g = float(times[i + hit[0]] - times[i])
        feats = _state_features(tick.obs, carrot, max_humans)
        xs.append(feats[int(np.argmin(feats[:, 13]))])
        ys.append(gamma ** (t_g * tick.obs.v_max_mps))
    return xs, ys


def _rl_targets(
    ticks: list[_Tick], backend: SimBackend, target: NumpyValue, gamma: float, cfg: TrainConfig, max_humans: int
) -> tuple[list[np.ndarray], list[float]]:
    """TD targets ``r + gamma^(dt v_pref) V'(s')`` for each visited state (goal: its own carrot)."""
    xs: list[np.ndarray] = []
    ys: list[float] = []
    collided = backend.outcome == "collision"
    for i in range(len(ticks)):
        now = ticks[i].obs
        carrot = ticks[i].carrot_W
        feats_now = _state_features(now, carrot, max_humans)
        pair = int(np.argmin(target(feats_now)))
        if i == len(ticks) - 1:
            if not backend.done:
                continue  # the time limit cut the episode: no next state
            y = COLLISION_REWARD if collided else GOAL_REWARD
        else:
            nxt = ticks[i + 1].obs
            gap = _min_gap(nxt)
            if float(np.linalg.norm(nxt.robot.position_W - carrot)) < 0.3:
                y = GOAL_REWARD
            else:
                reward = -0.1 + gap / 2.0 if gap < DISCOMFORT_DIST_M else 0.0
                v_next = float(np.min(target(_state_features(nxt, carrot, max_humans))))
                y = reward + gamma ** (cfg.dt_s * now.v_max_mps) * v_next
        xs.append(feats_now[pair])
        ys.append(float(y))
    return xs, ys


def _fit(
    net: ValueNetwork, opt: torch.optim.Optimizer, x: torch.Tensor, y: torch.Tensor, steps: int, batch: int, gen: torch.Generator
) -> float:
    loss_value = 0.0
    for _ in range(steps):
        idx = torch.randint(0, x.shape[0], (min(batch, x.shape[0]),), generator=gen)
        loss = torch.nn.functional.mse_loss(net(x[idx]), y[idx])
        opt.zero_grad()
        loss.backward()
        opt.step()
        loss_value = loss.item()
    return loss_value


def train_cadrl(cfg: TrainConfig, out: Path, progress: bool = True) -> dict[str, Any]:
    """Run the whole recipe and write the weights to ``out``; returns the recipe and figures."""
    from tqdm import tqdm

    torch.set_num_threads(1)
    torch.manual_seed(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    probe = CadrlPlanner(value=lambda f: np.zeros(f.shape[:-1]))
    gamma, lookahead_m, max_humans = probe.params.gamma, probe.params.lookahead_m, probe.params.max_humans
    started = time.perf_counter()
    total = cfg.imitation_episodes + cfg.rl_episodes
    bar = tqdm(total=total, desc="cadrl", unit="episode", file=sys.stderr, disable=not progress)

    xs: list[np.ndarray] = []
    ys: list[float] = []
    for k in range(cfg.imitation_episodes):
        ticks, _ = _run(_trial(rng, 10_000 + cfg.seed * 1000 + k), PsmmPlanner(), cfg, lookahead_m)
        x, y = _imitation_labels(ticks, gamma, max_humans)
        xs += x
        ys += y
        bar.update(1)
    x_im = np.array(xs)
    y_im = np.array(ys)
    mean, std = x_im.mean(axis=0), x_im.std(axis=0)
    net = ValueNetwork(mean, std)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    x_t = torch.as_tensor(x_im, dtype=torch.float32)
    y_t = torch.as_tensor(y_im, dtype=torch.float32)
    steps = max(1, cfg.imitation_epochs * len(x_im) // cfg.batch)
    imitation_loss = _fit(net, opt, x_t, y_t, steps, cfg.batch, gen)

    memory_x = list(x_im)
    memory_y = list(y_im)
    target = NumpyValue.from_network(net)
    outcomes: list[str] = []
    rl_loss = float("nan")
    for k in range(cfg.rl_episodes):
        eps = 0.5 - 0.4 * k / max(cfg.rl_episodes - 1, 1)
        planner = CadrlPlanner(value=NumpyValue.from_network(net), epsilon=eps, seed=cfg.seed * 7919 + k)
        ticks, backend = _run(_trial(rng, 20_000 + cfg.seed * 1000 + k), planner, cfg, lookahead_m)
        outcomes.append(str(backend.outcome))
        x, y = _rl_targets(ticks, backend, target, gamma, cfg, max_humans)
        memory_x += x
        memory_y += y
        if len(memory_x) > cfg.replay_size:
            memory_x = memory_x[-cfg.replay_size :]
            memory_y = memory_y[-cfg.replay_size :]
        mx = torch.as_tensor(np.array(memory_x), dtype=torch.float32)
        my = torch.as_tensor(np.array(memory_y), dtype=torch.float32)
        rl_loss = _fit(net, opt, mx, my, cfg.steps_per_episode, cfg.batch, gen)
        if (k + 1) % cfg.target_every == 0:
            target = NumpyValue.from_network(net)
        bar.update(1)
        bar.set_postfix(eps=f"{eps:.2f}", loss=f"{rl_loss:.4f}")
    bar.close()
    wall = time.perf_counter() - started
    last = outcomes[-20:]
    meta: dict[str, float | int | str] = {
        "seed": cfg.seed,
        "imitation_episodes": cfg.imitation_episodes,
        "rl_episodes": cfg.rl_episodes,
        "imitation_states": len(x_im),
        "imitation_loss": imitation_loss,
        "rl_loss": rl_loss,
        "replay_states": len(memory_x),
        "rl_collisions_last20": sum(1 for o in last if o == "collision"),
        "rl_successes_last20": sum(1 for o in last if o == "success"),
        "wall_time_s": round(wall, 1),
        "trained_at": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "command": f"peekpass train-baseline cadrl --seed {cfg.seed} --episodes {cfg.rl_episodes}",
    }
    save_weights(net, out, meta)
    return meta


def cli_train(args: argparse.Namespace) -> int:
    """``peekpass train-baseline cadrl [--seed N] [--episodes N] [--out PATH]``."""
    if args.name != "cadrl":
        raise UsageError(f"unknown baseline {args.name!r}; trainable baselines: cadrl")
    episodes = DEFAULT_RL_EPISODES if args.episodes is None else int(args.episodes)
    if episodes < 1:
        raise UsageError(f"--episodes must be >= 1, got {episodes}")
    imitation = max(2, min(40, episodes // 3 + 1))
    cfg = TrainConfig(seed=int(args.seed), rl_episodes=episodes, imitation_episodes=imitation)
    out = Path(args.out) if args.out else DEFAULT_WEIGHTS
    meta = train_cadrl(cfg, out)
    print(f"wrote {out}")
    for key, value in meta.items():
        print(f"  {key}: {value}")
    return 0

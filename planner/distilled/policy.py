"""The distilled policy: a small network that imitates the peek-and-pass planner's first primitive.

Sharma & How, "Look Before You Leap" (§VI) name imitation learning as the way
to make their planner fast enough for a robot at full speed. This module is
the policy's run-time half: the features it reads (the planner's own inputs,
robot-centred), the fixed set of choices it picks from, and a numpy forward
pass of the exported weights (no torch at run time; ``training.distilled``
trains the network in torch and writes the ``.npz`` this module loads).

**Choices.** The policy picks the *first primitive* of the peek planner's
candidate tree (``planner.primitives.build_library``): class
``c = i * first_turn_levels + j`` holds the speed target
``i / (first_speed_levels - 1) * v_max`` and the turn-rate target
``omega_levels[j]`` (``first_turn_levels`` values evenly spaced in
``[-omega_max, omega_max]``). With the default ``PlannerParams`` that is
5 x 7 = 35 classes for every robot profile: the speed targets scale with the
profile's top speed (3 m/s default, 1 m/s hardware), the index set stays the
same. Class ``(0, middle)`` is the full stop (candidate 0).

**Features** (one flat float vector, all in the robot frame ``R``, x ahead):

- the known static map and the visibility grid Y(t), sampled on a robot-centred
  ``CROP_ROWS x CROP_COLS`` lattice (``CROP_STEP_M`` apart, ``CROP_BACK_M`` behind
  to ``CROP_AHEAD_M`` ahead, ``CROP_HALF_WIDTH_M`` either side), each lattice
  cell the max over 2 x 2 sub-samples (so a 0.25 m wall is never stepped over);
  cells outside the map read as occupied and unseen;
- the ``NEAREST_HUMANS`` nearest tracked humans: position / ``POSITION_SCALE_M``,
  velocity / ``SPEED_SCALE_MPS``, a presence flag, and their recent motion (the
  displacement from the oldest point of the track's history to now, /
  ``POSITION_SCALE_M``; zeros when fewer are tracked);
- the goal direction (unit vector) and distance / ``GOAL_SCALE_M`` (clipped to 1);
- speed / v_max, turn rate / omega_max, v_max / ``SPEED_SCALE_MPS``;
- the planner's memory of the last tick (``PolicyMemory``): the executed
  first-primitive class (its speed level in [0, 1], its turn level in [-1, 1],
  a presence flag), the last maneuver label (one-hot over ``LABELS``), and the
  labeller's state (``planner.labels.ManeuverLabeler.memory``): its phase
  (one-hot over ``PHASES``), its largest lateral separation /
  ``POSITION_SCALE_M``, and the human it is about (relative position,
  velocity, presence; zeros when none or no longer tracked). The maneuver label
  of a plan depends on that state, so without it the label is not a function
  of the inputs.

``FEATURE_LAYOUT`` names the blocks in order with their sizes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from planner.config import PlannerParams
from planner.fast import base as kernels
from planner.fast.distilled import policy as fast
from planner.state import Maneuver, Observation

#: Where the shipped weights live (``peekpass train-distilled --out`` default).
WEIGHTS_PATH = Path(__file__).parents[1] / "weights" / "distilled.npz"

CROP_BACK_M = 2.0
"""Crop extent behind the robot [m]."""
CROP_AHEAD_M = 6.0
"""Crop extent ahead of the robot [m]."""
CROP_HALF_WIDTH_M = 2.5
"""Crop extent either side of the robot [m]."""
CROP_STEP_M = 0.25
"""Crop lattice spacing [m]."""
CROP_ROWS = int(round((CROP_AHEAD_M + CROP_BACK_M) / CROP_STEP_M))
CROP_COLS = int(round(2 * CROP_HALF_WIDTH_M / CROP_STEP_M)) + 1
NEAREST_HUMANS = 6
POSITION_SCALE_M = 5.0
"""Scale of human positions [m]."""
SPEED_SCALE_MPS = 3.0
"""Scale of velocities and of v_max [m/s]."""
GOAL_SCALE_M = 10.0
"""Scale of the goal distance [m]."""
HUMAN_FEATURES = 7
#: Auxiliary label head's classes, in order.
LABELS: tuple[Maneuver, ...] = tuple(Maneuver)
#: Phases of the labeller's memory (``planner.labels.ManeuverLabeler``), one-hot in the features.
PHASES: tuple[str, ...] = ("peek", "pass", "merge", "back")
#: The feature vector's blocks, in order: (name, size).
FEATURE_LAYOUT: tuple[tuple[str, int], ...] = (
    ("occupied", CROP_ROWS * CROP_COLS),
    ("unseen", CROP_ROWS * CROP_COLS),
    ("humans", NEAREST_HUMANS * HUMAN_FEATURES),
    ("goal", 3),
    ("ego", 3),
    ("last_class", 3),
    ("last_label", len(LABELS)),
    ("phase", len(PHASES)),
    ("max_sep", 1),
    ("target", 5),
)
FEATURE_SIZE = sum(size for _, size in FEATURE_LAYOUT)


def feature_slice(name: str) -> slice:
    """Where block ``name`` of ``FEATURE_LAYOUT`` lies in the feature vector."""
    start = 0
    for block, size in FEATURE_LAYOUT:
        if block == name:
            return slice(start, start + size)
        start += size
    raise KeyError(name)


@dataclass(frozen=True)
class PolicyMemory:
    """What the planner remembers from the last tick, as the policy reads it.

    Attributes:
        last_class: first-primitive class executed last tick (None: first tick).
        last_label: maneuver label of last tick's plan (None: first tick).
        phase: the labeller's phase (``PHASES`` or None).
        max_sep_m: the labeller's largest lateral separation from its human [m].
        target_id: track id of the human the labeller's maneuver is about (None: none).
    """

    last_class: int | None = None
    last_label: Maneuver | None = None
    phase: str | None = None
    max_sep_m: float = 0.0
    target_id: int | None = None


NO_MEMORY = PolicyMemory()


def _crop_lattice() -> np.ndarray:
    """``(CROP_ROWS * CROP_COLS * 4, 2)`` [m] sub-sample points in the robot frame."""
    ahead = -CROP_BACK_M + CROP_STEP_M * (np.arange(CROP_ROWS) + 0.5)
    side = -CROP_HALF_WIDTH_M + CROP_STEP_M * np.arange(CROP_COLS)
    xx, yy = np.meshgrid(ahead, side, indexing="ij")
    quarter = CROP_STEP_M / 4.0
    offsets = np.array([[-quarter, -quarter], [-quarter, quarter], [quarter, -quarter], [quarter, quarter]])
    base = np.stack([xx.ravel(), yy.ravel()], axis=1)
    return (base[:, None, :] + offsets[None, :, :]).reshape(-1, 2)


_LATTICE_R = _crop_lattice()
_LATTICE_X_R = np.ascontiguousarray(_LATTICE_R[:, 0])
_LATTICE_Y_R = np.ascontiguousarray(_LATTICE_R[:, 1])


def crop_cells_numpy(
    occupied: np.ndarray, visible: np.ndarray, base_col: float, base_row: float, inv_res: float,
    c: float, s: float, lx: np.ndarray, ly: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """``crop_cells`` in numpy (the reference)."""
    rows, cols = occupied.shape
    col_f = base_col + (lx * c - ly * s) * inv_res
    row_f = base_row + (lx * s + ly * c) * inv_res
    inside = (col_f >= 0.0) & (col_f < cols) & (row_f >= 0.0) & (row_f < rows)
    flat = np.clip(row_f, 0, rows - 1).astype(np.intp) * cols + np.clip(col_f, 0, cols - 1).astype(np.intp)
    occ = (np.take(occupied.ravel(), flat) | ~inside).reshape(-1, 4).max(axis=1)
    unseen = (~np.take(visible.ravel(), flat) | ~inside).reshape(-1, 4).max(axis=1)
    return occ, unseen


def crop_cells(
    occupied: np.ndarray,
    visible: np.ndarray,
    base_col: float,
    base_row: float,
    inv_res: float,
    cos_theta: float,
    sin_theta: float,
    lattice_x_R: np.ndarray,
    lattice_y_R: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Per crop cell, whether any of its four sub-samples is occupied, and whether any is unseen
    (compiled on the fast path: ``planner.fast.distilled.policy``).

    Args:
        occupied: ``(rows, cols)`` bool known static map.
        visible: ``(rows, cols)`` bool visibility grid.
        base_col: the robot's column in fractional cells, ``(x - origin_x) / res``.
        base_row: the robot's row in fractional cells, ``(y - origin_y) / res``.
        inv_res: ``1 / resolution`` [1/m].
        cos_theta: cosine of the robot's heading.
        sin_theta: sine of the robot's heading.
        lattice_x_R: ``(4 K,)`` [m] sub-sample x in the robot frame (four per crop cell, in order).
        lattice_y_R: ``(4 K,)`` [m] sub-sample y in the robot frame.

    Returns:
        ``(K,)`` bool occupied and ``(K,)`` bool unseen; a sub-sample off the map counts as both.
    """
    if kernels.numba is None or not kernels.compiled():
        return crop_cells_numpy(occupied, visible, base_col, base_row, inv_res, cos_theta, sin_theta, lattice_x_R, lattice_y_R)
    return fast.crop_cells(occupied, visible, base_col, base_row, inv_res, cos_theta, sin_theta, lattice_x_R, lattice_y_R)


def features(obs: Observation, params: PlannerParams, memory: PolicyMemory = NO_MEMORY) -> np.ndarray:
    """``(FEATURE_SIZE,)`` float32 policy input of ``obs`` and ``memory`` (see the module docstring).

    Raises:
        ValueError: the observation has no goal.
    """
    if obs.goal_W is None:
        raise ValueError("the observation has no goal")
    robot = obs.robot
    c, s = math.cos(robot.theta_rad), math.sin(robot.theta_rad)
    here = np.array([robot.x_m, robot.y_m])
    # R -> W: p_W = here + rot_W_R @ p_R; W -> R: rot_W_R.T @ (p_W - here)
    rot_W_R = np.array([[c, -s], [s, c]])
    g = obs.grid
    inv_res = 1.0 / g.resolution_m
    # The lattice in fractional cells of the global grid: the robot's cell plus the rotated offsets.
    occupied, unseen = crop_cells(
        obs.static_occupied, obs.visible, (robot.x_m - g.origin_x_m) * inv_res, (robot.y_m - g.origin_y_m) * inv_res,
        inv_res, c, s, _LATTICE_X_R, _LATTICE_Y_R,
    )

    humans = np.zeros((NEAREST_HUMANS, HUMAN_FEATURES))
    target = np.zeros(5)
    if obs.tracks:
        pos = np.array([t.position_W for t in obs.tracks], dtype=float).reshape(-1, 2) - here
        vel = np.array([t.velocity_W for t in obs.tracks], dtype=float).reshape(-1, 2)
        nearest = np.argsort(np.hypot(pos[:, 0], pos[:, 1]), kind="stable")[:NEAREST_HUMANS]
        k = nearest.size
        moved = np.array(
            [np.asarray(obs.tracks[i].position_W, dtype=float) - np.asarray(obs.tracks[i].history_W, dtype=float)[0]
             if len(obs.tracks[i].history_W) else np.zeros(2) for i in nearest]
        ).reshape(-1, 2)
        humans[:k, 0:2] = (pos[nearest] @ rot_W_R) / POSITION_SCALE_M
        humans[:k, 2:4] = (vel[nearest] @ rot_W_R) / SPEED_SCALE_MPS
        humans[:k, 4] = 1.0
        humans[:k, 5:7] = (moved @ rot_W_R) / POSITION_SCALE_M
        if memory.target_id is not None:
            for i, track in enumerate(obs.tracks):
                if track.track_id == memory.target_id:
                    target[0:2] = (pos[i] @ rot_W_R) / POSITION_SCALE_M
                    target[2:4] = (vel[i] @ rot_W_R) / SPEED_SCALE_MPS
                    target[4] = 1.0
                    break

    to_goal_R = (np.asarray(obs.goal_W, dtype=float) - here) @ rot_W_R
    dist = float(np.hypot(*to_goal_R))
    goal = np.array([*(to_goal_R / max(dist, 1e-9)), min(1.0, dist / GOAL_SCALE_M)])
    v_max = min(params.v_max_mps or np.inf, obs.v_max_mps)
    ego = np.array([robot.v_mps / v_max, robot.omega_radps / params.omega_max_radps, v_max / SPEED_SCALE_MPS])
    last = np.zeros(3 + len(LABELS) + len(PHASES) + 1)
    if memory.last_class is not None:
        turns = params.first_turn_levels
        speed_level, turn_level = divmod(int(memory.last_class), turns)
        last[0] = speed_level / max(params.first_speed_levels - 1, 1)
        last[1] = (2.0 * turn_level / (turns - 1) - 1.0) if turns > 1 else 0.0
        last[2] = 1.0
    if memory.last_label is not None:
        last[3 + LABELS.index(Maneuver(memory.last_label))] = 1.0
    if memory.phase in PHASES:
        last[3 + len(LABELS) + PHASES.index(memory.phase)] = 1.0
    last[-1] = memory.max_sep_m / POSITION_SCALE_M
    return np.concatenate([occupied, unseen, humans.ravel(), goal, ego, last, target]).astype(np.float32)


def class_count(params: PlannerParams) -> int:
    """Number of first-primitive classes: ``first_speed_levels * first_turn_levels``."""
    return params.first_speed_levels * params.first_turn_levels


def class_targets(params: PlannerParams, v_max_mps: float) -> tuple[np.ndarray, np.ndarray]:
    """``(C,)`` speed targets [m/s] and ``(C,)`` turn-rate targets [rad/s] of each class."""
    v_first = np.linspace(0.0, v_max_mps, params.first_speed_levels)
    if params.first_turn_levels == 1:
        w_first = np.zeros(1)
    else:
        w_first = np.linspace(-params.omega_max_radps, params.omega_max_radps, params.first_turn_levels)
    v, w = np.meshgrid(v_first, w_first, indexing="ij")
    return v.ravel(), w.ravel()


def stop_class(params: PlannerParams) -> int:
    """The class of the full stop (speed 0, turn rate 0)."""
    return params.first_turn_levels // 2


@dataclass(frozen=True)
class GuardCaps:
    """Caps on the chosen candidate's risk terms; above any, the tick falls back to the full planner.

    Attributes:
        p_static: static collision probability p_coll^0 (costmap) [-].
        p_human: observed-human collision CVaR, summed over humans [-].
        p_contact: observed-human contact CVaR, summed over humans [-].
        rho: unseen-space risk rho [-].
    """

    p_static: float
    p_human: float
    p_contact: float
    rho: float

    def exceeded(self, extras: dict[str, float]) -> list[str]:
        """Names of the terms in ``extras`` above their caps (a missing term counts as 0)."""
        return [name for name, cap in self.__dict__.items() if float(extras.get(name, 0.0)) > cap]


@dataclass(frozen=True)
class DistilledPolicy:
    """The MLP's weights (numpy forward pass) and the guard's caps.

    Attributes:
        layers: ``(W, b)`` of each hidden layer (ReLU), ``W: (in, out)``.
        action_head: ``(W, b)`` of the first-primitive logits ``(C,)``.
        label_head: ``(W, b)`` of the maneuver-label logits ``(len(LABELS),)``.
        mean: ``(FEATURE_SIZE,)`` feature normalisation offset.
        scale: ``(FEATURE_SIZE,)`` feature normalisation divisor.
        caps: the guard's caps.
    """

    layers: tuple[tuple[np.ndarray, np.ndarray], ...]
    action_head: tuple[np.ndarray, np.ndarray]
    label_head: tuple[np.ndarray, np.ndarray]
    mean: np.ndarray
    scale: np.ndarray
    caps: GuardCaps

    def logits(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Action logits ``(..., C)`` and label logits ``(..., L)`` of features ``x: (..., FEATURE_SIZE)``."""
        h = (np.asarray(x, dtype=np.float32) - self.mean) / self.scale
        for w, b in self.layers:
            h = np.maximum(h @ w + b, 0.0)
        return h @ self.action_head[0] + self.action_head[1], h @ self.label_head[0] + self.label_head[1]

    def save(self, path: str | Path) -> None:
        """Write the weights and caps to an ``.npz``."""
        arrays: dict[str, np.ndarray] = {"mean": self.mean, "scale": self.scale}
        for i, (w, b) in enumerate(self.layers):
            arrays[f"layer{i}_w"], arrays[f"layer{i}_b"] = w, b
        arrays["action_w"], arrays["action_b"] = self.action_head
        arrays["label_w"], arrays["label_b"] = self.label_head
        for name, cap in self.caps.__dict__.items():
            arrays[f"cap_{name}"] = np.asarray(cap)
        arrays["feature_size"] = np.asarray(FEATURE_SIZE)
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, **arrays)  # type: ignore[arg-type]  # numpy stubs type **kwds as bool

    @staticmethod
    def load(path: str | Path = WEIGHTS_PATH) -> DistilledPolicy:
        """Read weights written by ``save``.

        Raises:
            FileNotFoundError: no file at ``path``.
            ValueError: the file was written for another feature layout.
        """
        with np.load(path) as data:
            if int(data["feature_size"]) != FEATURE_SIZE:
                raise ValueError(f"{path}: weights for {int(data['feature_size'])} features, this code makes {FEATURE_SIZE}")
            count = sum(1 for key in data.files if key.startswith("layer") and key.endswith("_w"))
            layers = tuple((data[f"layer{i}_w"].astype(np.float32), data[f"layer{i}_b"].astype(np.float32)) for i in range(count))
            caps = GuardCaps(**{name: float(data[f"cap_{name}"]) for name in GuardCaps.__dataclass_fields__})
            return DistilledPolicy(
                layers=layers,
                action_head=(data["action_w"].astype(np.float32), data["action_b"].astype(np.float32)),
                label_head=(data["label_w"].astype(np.float32), data["label_b"].astype(np.float32)),
                mean=data["mean"].astype(np.float32),
                scale=data["scale"].astype(np.float32),
                caps=caps,
            )

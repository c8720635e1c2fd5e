"""One episode of an experiment sweep, named by a content hash.

A sweep is a list of ``EpisodeConfig``: which scenario, which planner (with any
parameter overrides, e.g. the weights ``c1`` and ``c3`` of Sharma & How's cost
``J = c1 * goal_linear_gain_m * mean_t ||x(t) - x_g|| + c2 p_coll + c3 rho``), which seed and which
simulator knobs. Its ``key`` hashes exactly those fields, so an episode run for
one figure is found again by every other figure that needs the same run (the
social figure reuses the length figure's episodes this way), and a sweep that
is stopped and restarted skips what is already done.

Reference: A. Sharma and J. P. How, "Look Before You Leap: Socially Acceptable
High-Speed Ground Robot Navigation in Crowded Hallways".
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

#: Bump when the meaning of a stored result changes, so old results are not reused.
#: 4: a sampling planner samples with the episode's seed (it used seed 0 for every episode before);
#:    contacts with the robot at rest no longer end an episode, and an episode can end "stuck".
#: 5: episodes run the shipped stack (planner + governor) unless ``stack == "raw"``; ``stack`` is keyed.
RESULT_SCHEMA = 5

#: Environments an episode can run in.
ENVS = ("peekpass", "highway")

#: What runs: planner + governor as ``serve`` runs them, or the planner alone
#: (``experiments.episode.run_episode``'s ``raw``; highway-env episodes are always raw).
STACKS = ("shipped", "raw")


#: Optional named fields, left out of ``to_dict`` and the key when None (old keys stay valid).
_OPTIONAL_NAMES = ("predictor", "rear_model", "rear_walkers", "perception", "crowd_model")
#: Optional numeric fields, likewise left out when None.
_OPTIONAL_NUMBERS = ("hold_m", "walker_speed_limit_mps", "hidden_speed_bound_mps")


class ConfigError(ValueError):
    """An episode configuration is invalid (names the offending field)."""


@dataclass(frozen=True)
class EpisodeConfig:
    """Everything that determines one episode's outcome.

    Attributes:
        scenario: scenario name (``sim.scenarios.SCENARIOS``), or the highway
            adapter's scenario when ``env == "highway"``.
        planner: planner name (``planner.registry.PLANNERS``).
        seed: episode seed.
        human_speed_mps: walker speed override [m/s], None for the scenario's.
        width_m: hallway width override [m], None for the scenario's.
        density: humans per 10 m of hallway, None for the scenario's.
        max_time_s: episode time limit [s], None for the scenario's.
        planner_params: planner keyword overrides, sorted by name.
        env: ``"peekpass"`` (built-in simulator) or ``"highway"`` (highway-env).
        predictor: human predictor of a peek-family planner
            (``planner.prediction.factory.PREDICTORS``), None for the planner's
            default. Left out of ``to_dict`` and the key when None, so the
            episodes of sweeps without predictor arms keep their keys.
        rear_model: rear model of a peek-family planner's prediction
            (``planner.prediction.rear_yield.REAR_MODELS``), None for the
            planner's default; left out of ``to_dict`` and the key when None.
        rear_walkers: how the simulated walkers behave behind a slower body
            (``sim.steering.REAR_WALKERS``), None for the scenario's
            (``legacy``); left out of ``to_dict`` and the key when None.
        hold_m: hold distance of a forced-emergence scene [m] (``sim.emergence``),
            None for the scene's default; left out of ``to_dict`` and the key when None.
        perception: where the planner's tracks come from, a ``perception.perception_spec``
            text (the lidar tracker and its faults), None for truth (the simulator's visible
            humans); left out of ``to_dict`` and the key when None.
        stack: ``"shipped"`` (planner + governor, as ``serve``) or ``"raw"`` (the planner
            alone, its fail-safe off); always in ``to_dict`` and the key.
        crowd_model: who moves the simulated people (``sim.scenarios.CROWD_MODELS``), None
            for the built-in social force; left out of ``to_dict`` and the key when None.
        walker_speed_limit_mps: every simulated person's speed at most this [m/s], None for
            the crowd's own cap; left out of ``to_dict`` and the key when None.
        hidden_speed_bound_mps: the fail-safe's hidden-speed bound of planner and governor
            (``run_episode``'s ``hidden_speed_bound``) [m/s], None for the defaults; left out of
            ``to_dict`` and the key when None.
    """

    scenario: str
    planner: str
    seed: int
    human_speed_mps: float | None = None
    width_m: float | None = None
    density: float | None = None
    max_time_s: float | None = None
    planner_params: tuple[tuple[str, float], ...] = field(default=())
    env: str = "peekpass"
    predictor: str | None = None
    rear_model: str | None = None
    rear_walkers: str | None = None
    hold_m: float | None = None
    perception: str | None = None
    stack: str = "shipped"
    crowd_model: str | None = None
    walker_speed_limit_mps: float | None = None
    hidden_speed_bound_mps: float | None = None

    def __post_init__(self) -> None:
        if not self.scenario:
            raise ConfigError("scenario must be a non-empty name")
        if not self.planner:
            raise ConfigError("planner must be a non-empty name")
        if self.env not in ENVS:
            raise ConfigError(f"env must be one of {ENVS}, got {self.env!r}")
        if self.stack not in STACKS:
            raise ConfigError(f"stack must be one of {STACKS}, got {self.stack!r}")
        for name in ("human_speed_mps", "width_m", "density", "max_time_s", *_OPTIONAL_NUMBERS):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value >= 0.0):
                raise ConfigError(f"{name} must be a finite number >= 0, got {value}")
        for name in _OPTIONAL_NAMES:
            value = getattr(self, name)
            if value is not None and not value:
                raise ConfigError(f"{name} must be a non-empty name or None")
        names = [name for name, _ in self.planner_params]
        if names != sorted(set(names)):
            raise ConfigError("planner_params must be sorted by name without repeats")

    @staticmethod
    def with_params(
        scenario: str, planner: str, seed: int, params: dict[str, float] | None = None, **kw: Any
    ) -> EpisodeConfig:
        """Build a config from a plain parameter dict (sorted for a stable key)."""
        items = tuple(sorted((k, float(v)) for k, v in (params or {}).items()))
        return EpisodeConfig(scenario=scenario, planner=planner, seed=seed, planner_params=items, **kw)

    @property
    def params(self) -> dict[str, float]:
        """Planner overrides as keyword arguments."""
        return dict(self.planner_params)

    @property
    def planner_choices(self) -> dict[str, str]:
        """The named choices of the planner (``predictor``, ``rear_model``) that are set."""
        return {k: v for k, v in (("predictor", self.predictor), ("rear_model", self.rear_model)) if v is not None}

    @property
    def arm(self) -> str:
        """The arm's label in rows and figures: the planner, ``+predictor`` when one is chosen,
        ``+rear-<model>`` when a rear model is, ``+<perception spec>`` with the tracker."""
        label = self.planner if self.predictor is None else f"{self.planner}+{self.predictor}"
        label = label if self.rear_model is None else f"{label}+rear-{self.rear_model}"
        return label if self.perception is None else f"{label}+{self.perception}"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (planner_params as a dict; no ``predictor``, ``rear_model``,
        ``rear_walkers``, ``hold_m``, ``perception``, ``crowd_model``, ``walker_speed_limit_mps``,
        ``hidden_speed_bound_mps`` entries when they are None)."""
        data = asdict(self)
        data["planner_params"] = self.params
        for name in (*_OPTIONAL_NAMES, *_OPTIONAL_NUMBERS):
            if data[name] is None:
                del data[name]
        return data

    @staticmethod
    def from_dict(data: dict[str, Any]) -> EpisodeConfig:
        """Inverse of ``to_dict``."""
        fields = dict(data)
        params = fields.pop("planner_params", {}) or {}
        return EpisodeConfig.with_params(
            fields.pop("scenario"), fields.pop("planner"), int(fields.pop("seed")), params, **fields
        )

    @property
    def key(self) -> str:
        """Content hash of the config (16 hex digits), stable across runs and machines."""
        text = json.dumps({"schema": RESULT_SCHEMA, **self.to_dict()}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def row_fields(self) -> dict[str, Any]:
        """Flat CSV columns for this config: its fields plus one ``param_<name>`` per override.

        ``planner`` holds the :attr:`arm` label (``peek+resmix``), so figures and
        summaries keep predictor arms apart; ``predictor`` (when set) the predictor itself.
        """
        row: dict[str, Any] = {"config_hash": self.key}
        for name, value in self.to_dict().items():
            if name != "planner_params":
                row[name] = value
        row["planner"] = self.arm
        for name, value in self.planner_params:
            row[f"param_{name}"] = value
        return row


def predictor_arms(
    configs: Sequence[EpisodeConfig], predictors: Sequence[str], default: str, uses_predictor: Callable[[str], bool]
) -> list[EpisodeConfig]:
    """Run every predictor as an arm: each config of a predicting planner once per predictor.

    Args:
        configs: the figure's episodes.
        predictors: predictor names, in arm order.
        default: the planners' default predictor; its arm keeps ``predictor=None``,
            so those episodes (and their keys) are the ones a sweep without arms runs.
        uses_predictor: whether a planner name takes a predictor; other
            planners' configs are kept once, unchanged.

    Raises:
        ConfigError: no predictors, or one named twice.
    """
    if not predictors or len(set(predictors)) != len(predictors):
        raise ConfigError(f"predictors must be distinct names, got {list(predictors)}")
    out: list[EpisodeConfig] = []
    for config in configs:
        if not uses_predictor(config.planner):
            out.append(config)
            continue
        for name in predictors:
            out.append(replace(config, predictor=None if name == default else name))
    return out


def rear_model_arms(
    configs: Sequence[EpisodeConfig], rear_models: Sequence[str], uses_predictor: Callable[[str], bool]
) -> list[EpisodeConfig]:
    """Run every rear model as an arm: each config of a predicting planner once per rear model.

    Args:
        configs: the figure's episodes.
        rear_models: rear model names, in arm order (each arm sets ``rear_model``).
        uses_predictor: whether a planner name takes a predictor (and so a rear
            model); other planners' configs are kept once, unchanged.

    Raises:
        ConfigError: no rear models, or one named twice.
    """
    if not rear_models or len(set(rear_models)) != len(rear_models):
        raise ConfigError(f"rear models must be distinct names, got {list(rear_models)}")
    out: list[EpisodeConfig] = []
    for config in configs:
        if not uses_predictor(config.planner):
            out.append(config)
            continue
        out.extend(replace(config, rear_model=name) for name in rear_models)
    return out

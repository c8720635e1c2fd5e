"""What a tuning job runs: parameter ranges, seeds and walker speeds, turned into sweep episodes.

A job varies one or more planner parameters of the peek-and-pass planner of
Sharma & How ("Look Before You Leap") over ``lo:hi:n`` ranges (``n`` evenly
spaced values, both ends included); every other parameter keeps the value it
had when the job started (``base_params``: the live values that differ from
the planner's defaults). Seeds must lie below ``MAX_TUNING_SEED``: the
evaluation protocol (docs/RESULTS.md) keeps seeds from 1000 up for evaluation,
which no tuning may see. Each (setting, seed, walker speed) is one
``experiments.sweeps.config.EpisodeConfig``, so a tuning episode has the same
content hash as the same sweep episode.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from functools import lru_cache
from typing import Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from experiments.names import PlannerName, ScenarioName
from experiments.sweeps.config import EpisodeConfig
from planner.registry import make_planner
from sim.scenarios import make_scenario

#: seeds at or above this are the evaluation range (docs/RESULTS.md) and refused
MAX_TUNING_SEED = 1000
#: most values of one range
MAX_RANGE_VALUES = 50
#: most episodes of one job (settings x seeds x walker speeds)
MAX_EPISODES = 5000
#: highest walker speed accepted [m/s] (``sim.scenarios.MAX_HUMAN_SPEED_MPS``)
MAX_HUMAN_SPEED_MPS = 3.5
#: digits kept of a grid value, so 0.1 + 0.2 style noise never changes a content hash
GRID_DIGITS = 10
#: the dashboard workbench's starting job (``GET /api/tuning`` ``defaults``): planner parameters as
#: ``(name, lo, hi, n)``, and seeds
DEFAULT_RANGES: tuple[tuple[str, float, float, int], ...] = (("alpha_peek", 0.05, 0.5, 4), ("eps_peek", 0.0, 0.1, 3))
DEFAULT_SEEDS: tuple[int, ...] = (0, 1)


class ParamRange(BaseModel):
    """``n`` evenly spaced values of one planner parameter from ``lo`` to ``hi`` (both included)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    name: str = Field(min_length=1, max_length=64, description="planner parameter name, e.g. alpha_peek")
    lo: float = Field(description="first value")
    hi: float = Field(description="last value (>= lo)")
    n: int = Field(ge=1, le=MAX_RANGE_VALUES, description="number of values (1: lo only, which must equal hi)")

    @model_validator(mode="after")
    def _ordered(self) -> ParamRange:
        if self.hi < self.lo:
            raise ValueError(f"{self.name}: hi ({self.hi:g}) must be >= lo ({self.lo:g})")
        if self.n == 1 and self.hi != self.lo:
            raise ValueError(f"{self.name}: one value (n=1) needs lo == hi")
        if self.n > 1 and self.hi == self.lo:
            raise ValueError(f"{self.name}: {self.n} values need hi > lo")
        return self

    @property
    def values(self) -> tuple[float, ...]:
        if self.n == 1:
            return (self.lo,)
        step = (self.hi - self.lo) / (self.n - 1)
        return tuple(round(self.lo + i * step, GRID_DIGITS) for i in range(self.n - 1)) + (self.hi,)

    @staticmethod
    def parse(text: str) -> ParamRange:
        """``name=lo:hi:n`` (the CLI's ``--range``).

        Raises: ValueError naming what is wrong (pydantic's ValidationError for bad numbers).
        """
        name, sep, rest = text.partition("=")
        parts = rest.split(":")
        if not sep or len(parts) != 3:
            raise ValueError(f"range {text!r} must be NAME=LO:HI:N, e.g. alpha_peek=0.05:0.5:6")
        return ParamRange(name=name.strip(), lo=parts[0], hi=parts[1], n=parts[2])  # type: ignore[arg-type]


@lru_cache(maxsize=16)
def _default_params(planner: str) -> tuple[type[BaseModel], tuple[tuple[str, Any], ...]] | None:
    """The planner's parameter model and its default values (None: the planner has none)."""
    params = getattr(make_planner(planner), "params", None)
    if not isinstance(params, BaseModel):
        return None
    return type(params), tuple(params.model_dump().items())


def default_params(planner: str) -> dict[str, Any]:
    """The planner's default parameter values (empty when it has none).

    Raises: planner.registry.UnknownPlannerError naming the valid planners.
    """
    found = _default_params(planner)
    return {} if found is None else dict(found[1])


def overrides_from(live: Mapping[str, Any], defaults: Mapping[str, Any]) -> dict[str, float]:
    """The numeric live values that differ from the defaults (what a job carries over)."""
    out = {}
    for name, value in live.items():
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            continue
        if name in defaults and defaults[name] != value:
            out[name] = float(value)
    return out


def _check_values(planner: str, base: Mapping[str, float], changes: Mapping[str, float]) -> str | None:
    """The planner model's complaint about ``base`` + ``changes``, or None when they validate."""
    found = _default_params(planner)
    if found is None:
        return f"planner {planner!r} has no tunable parameters"
    model, defaults = found
    try:
        model.model_validate({**dict(defaults), **base, **changes})
    except ValidationError as exc:
        first = exc.errors()[0]
        name = ".".join(str(p) for p in first.get("loc", ())) or "params"
        return f"{name}: {first.get('msg', 'invalid')}"
    return None


class TuningSpec(BaseModel):
    """One tuning job: what to vary, over which episodes.

    Validated like ``PATCH /api/params``: every range end is checked by the
    planner's own parameter model; a bad field is named in the error.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    scenario: ScenarioName = Field(min_length=1, max_length=64, description="scenario name (sim.scenarios.SCENARIOS)")
    planner: PlannerName = Field(default="peek", min_length=1, max_length=64, description="planner name")
    base_params: dict[str, float] = Field(
        default_factory=dict, description="values of the parameters not varied (live values at the start)")
    ranges: tuple[ParamRange, ...] = Field(min_length=1, max_length=4, description="parameters to vary")
    seeds: tuple[int, ...] = Field(min_length=1, max_length=200,
                                   description=f"episode seeds, each in [0, {MAX_TUNING_SEED})")
    human_speeds_mps: tuple[float, ...] = Field(
        default=(), max_length=20, description="walker speeds [m/s] (empty: the scenario's own)")
    max_time_s: float | None = Field(default=None, gt=0.0, le=3600.0,
                                     description="episode time limit [s] (None: the scenario's)")
    stack: Literal["shipped", "raw"] = Field(
        default="shipped", description="shipped: planner + governor as serve runs them; raw: the planner alone")

    @field_validator("seeds")
    @classmethod
    def _tuning_seeds(cls, value: tuple[int, ...]) -> tuple[int, ...]:
        bad = [s for s in value if not 0 <= s < MAX_TUNING_SEED]
        if bad:
            raise ValueError(f"seeds must lie in [0, {MAX_TUNING_SEED}) (seeds from {MAX_TUNING_SEED} up are "
                             f"kept for evaluation); got {bad[:5]}")
        if len(set(value)) != len(value):
            raise ValueError("seeds must not repeat")
        return value

    @field_validator("human_speeds_mps")
    @classmethod
    def _speeds(cls, value: tuple[float, ...]) -> tuple[float, ...]:
        bad = [s for s in value if not 0.0 <= s <= MAX_HUMAN_SPEED_MPS]
        if bad:
            raise ValueError(f"walker speeds must lie in [0, {MAX_HUMAN_SPEED_MPS}] m/s; got {bad[:5]}")
        return value

    @field_validator("base_params")
    @classmethod
    def _valid_base(cls, value: dict[str, float], info: ValidationInfo) -> dict[str, float]:
        planner = info.data.get("planner")
        if planner is not None:
            problem = _check_values(planner, value, {})
            if problem is not None:
                raise ValueError(problem)
        return value

    @field_validator("ranges")
    @classmethod
    def _valid_for_the_planner(cls, value: tuple[ParamRange, ...], info: ValidationInfo) -> tuple[ParamRange, ...]:
        planner, base = info.data.get("planner"), info.data.get("base_params")
        names = [r.name for r in value]
        if len(set(names)) != len(names):
            raise ValueError(f"each parameter at most once, got {names}")
        if planner is None or base is None:
            return value  # reported under their own names
        for i, rng in enumerate(value):
            for end, bound in (("lo", rng.lo), ("hi", rng.hi)):
                problem = _check_values(planner, base, {rng.name: bound})
                if problem is not None:
                    raise ValueError(f"ranges[{i}].{end} ({rng.name}={bound:g}): {problem}")
        return value

    @model_validator(mode="after")
    def _not_too_many(self) -> TuningSpec:
        if self.episode_count > MAX_EPISODES:
            raise ValueError(f"{self.episode_count} episodes; at most {MAX_EPISODES} per job")
        return self

    @property
    def settings(self) -> list[dict[str, float]]:
        """Every combination of the range values, first range slowest."""
        names = [r.name for r in self.ranges]
        return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*(r.values for r in self.ranges))]

    @property
    def episode_count(self) -> int:
        return math.prod(r.n for r in self.ranges) * len(self.seeds) * max(1, len(self.human_speeds_mps))

    def configs(self) -> list[tuple[dict[str, float], EpisodeConfig]]:
        """Each episode with its setting, settings slowest, then seeds, then walker speeds."""
        speeds: tuple[float | None, ...] = self.human_speeds_mps or (None,)
        out = []
        for setting in self.settings:
            params = {**self.base_params, **setting}
            for seed in self.seeds:
                for speed in speeds:
                    config = EpisodeConfig.with_params(self.scenario, self.planner, seed, params,
                                                       human_speed_mps=speed, max_time_s=self.max_time_s,
                                                       stack=self.stack)
                    out.append((setting, config))
        return out


@lru_cache(maxsize=4096)
def _scenario_limit_s(scenario: str, seed: int, human_speed_mps: float | None) -> float:
    return float(make_scenario(scenario, seed=seed, human_speed=human_speed_mps).max_time_s)


def time_limit_s(config: EpisodeConfig) -> float:
    """An episode's time limit [s]: its ``max_time_s`` or its scenario's (which depends on the walker speed)."""
    if config.max_time_s is not None:
        return float(config.max_time_s)
    return _scenario_limit_s(config.scenario, config.seed, config.human_speed_mps)

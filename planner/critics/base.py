"""The critic interface and the tick context every critic scores.

A critic is one term of the peek-and-pass cost of Sharma & How, "Look Before
You Leap: Socially Acceptable High-Speed Ground Robot Navigation in Crowded
Hallways" (§IV), shaped like a critic of Nav2's MPPI controller: a name, the
parameters it reads (its weight among them) and ``score(context)``, the
weighted cost of every candidate. The planner builds one ``TickContext`` per
tick (rollouts, local map, predicted samples, Psi, the shared-prefix
structure) and sums the critics' scores.

Parameters stay flat fields of ``planner.config.PlannerParams`` (the names the
dashboard PATCHes, the CLI and the tests use); a critic declares which of them
it reads, and a declaration that names no field fails when the class is
defined. It reads them through a typed view of its own (a ``CriticParams``
dataclass, as Nav2 MPPI's critics read theirs under their own name), built once
per tick: ``ctx.shared(GoalParams.of_tick)``.
"""

from __future__ import annotations

import functools
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar, Self, TypeVar

import numpy as np

from planner.config import PlannerParams
from planner.failsafe import FailsafeTick
from planner.footprint import WallSegments
from planner.mapping import LocalMap
from planner.primitives import SharedPrefix, V
from planner.state import HumanTrack

_T = TypeVar("_T")


@dataclass(frozen=True)
class TickContext:
    """Everything the critics of one tick read; built once by the planner.

    Attributes:
        params: the parameters of this tick.
        states: ``(N, T+1, 5)`` rollout rows ``(x, y, theta, v, omega)``; row 0 is the start.
        local_goal_W: ``(2,)`` [m] the goal pulled to at most ``params.local_goal_m`` from the robot.
        v_max_mps: top speed of this tick (the lower of the parameters' and the observation's) [m/s].
        robot_radius_m: robot body radius [m].
        tracks: the tracked humans, in the order of ``samples_W``.
        local: the local costmap, visibility and frontier.
        p_static: ``(N,)`` p_coll^0, the worst costmap value along each rollout (1: hits a wall).
        free: ``(F,)`` indices of the candidates clear of walls (``p_static < 1``) and, with the
            fail-safe on, admissible; the risk terms score only these and are 0 elsewhere.
        prefix: shared-prefix structure of the ``free`` candidates, in that order.
        samples_W: ``(H, S, T, 2)`` [m] predicted samples of each tracked human.
        psi_W: ``(P, T, 2)`` [m] hypothetical humans entering from the frontier (P = 0 when no
            critic of the planner ``uses_frontier_psi``).
        prediction_fallback: why the chosen predictor did not give ``samples_W`` ('' when it did).
        seed: the tick's sampling seed (a critic that samples draws from ``[seed, its own stream]``).
        walls: the static map's walls as segments near the candidates (``planner.footprint``).
        guard_approximations: built by the ``distilled`` planner's guard, whose compiled
            paths approximate peek's (docs/PLANNER.md, "Distilled planner"): the hidden Psi's
            nearest-seen-cell transform breaks ties differently (``planner.risk.unseen_in_reach``) and
            the pair terms' closest approach is float64 (``planner.closest_approach.closest_approach_pruned``).
        failsafe: the fail-safe test of the candidates (``planner.failsafe``; None when off).
    """

    params: PlannerParams
    states: np.ndarray
    local_goal_W: np.ndarray
    v_max_mps: float
    robot_radius_m: float
    tracks: tuple[HumanTrack, ...]
    local: LocalMap
    p_static: np.ndarray
    free: np.ndarray
    prefix: SharedPrefix
    samples_W: np.ndarray
    psi_W: np.ndarray
    prediction_fallback: str = ""
    seed: int = 0
    walls: WallSegments = field(default_factory=WallSegments.empty)
    guard_approximations: bool = False
    failsafe: FailsafeTick | None = None
    # Results of ``shared``; not an argument, so ``dataclasses.replace`` starts a fresh one.
    _memo: dict[Callable[..., Any], Any] = field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def size(self) -> int:
        """Number of candidates N."""
        return int(self.states.shape[0])

    @functools.cached_property
    def xy(self) -> np.ndarray:
        """``(N, T, 2)`` [m] candidate positions at steps 1..T."""
        return self.states[:, 1:, :2]

    @functools.cached_property
    def free_xy(self) -> np.ndarray:
        """``(F, T, 2)`` [m] positions of the ``free`` candidates at steps 1..T."""
        return self.xy[self.free]

    @functools.cached_property
    def free_speed_mps(self) -> np.ndarray:
        """``(F, T)`` [m/s] speeds of the ``free`` candidates at steps 1..T."""
        return self.states[:, 1:, V][self.free]

    @functools.cached_property
    def mean_path_W(self) -> np.ndarray:
        """``(H, T, 2)`` [m] each tracked human's mean predicted path (the mean over its samples)."""
        samples = self.samples_W
        return samples.mean(axis=1) if samples.shape[0] else np.zeros((0, self.params.horizon_steps, 2))

    def feasible(self, total: np.ndarray) -> np.ndarray:
        """``(N,)`` bool: the candidates a planner may pick: clear of walls, a finite cost and,
        with the fail-safe on, admissible."""
        ok = (self.p_static < 1.0) & np.isfinite(total)
        if self.failsafe is not None:
            ok &= self.failsafe.admissible
        return np.asarray(ok)

    def scatter(self, values_free: np.ndarray) -> np.ndarray:
        """``(N,)`` with ``values_free`` ``(F,)`` at the ``free`` candidates, 0 elsewhere."""
        out = np.zeros(self.size)
        out[self.free] = values_free
        return out

    def shared(self, evaluate: Callable[[TickContext], _T]) -> _T:
        """``evaluate(self)``, computed once per tick however many critics ask for it.

        Critics whose terms come out of one computation (the observed-human
        CVaR and the contact CVaR share their pairwise distances) call the same
        module-level function through this.
        """
        if evaluate not in self._memo:
            self._memo[evaluate] = evaluate(self)
        result: _T = self._memo[evaluate]
        return result


@dataclass(frozen=True)
class CriticParams:
    """A critic's typed view of the ``PlannerParams`` it reads (subclass it as a frozen dataclass).

    Each field is named as the ``PlannerParams`` field (or derived property, such as
    ``horizon_steps``) it copies, so the view is built from the names alone.
    """

    @classmethod
    def of(cls, p: PlannerParams) -> Self:
        """The view of ``p``."""
        return cls(**{f.name: getattr(p, f.name) for f in fields(cls)})

    @classmethod
    def of_tick(cls, ctx: TickContext) -> Self:
        """The view of the tick's parameters; call through ``ctx.shared(View.of_tick)``."""
        return cls.of(ctx.params)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The names of the view, in its order."""
        return tuple(f.name for f in fields(cls))


class Critic(ABC):
    """One weighted cost term over every candidate.

    Class attributes:
        name: key of the term in ``ScoredCandidate.terms`` and ``PeekPassPlanner.last_terms``.
        weight: the ``PlannerParams`` field that weighs the term.
        params: every ``PlannerParams`` field the term owns, ``weight`` included.
        view: the typed view the term reads its parameters through (``params`` and any
            shared ones, such as ``dt_s``).
        uses_frontier_psi: the term reads ``TickContext.psi_W``.
    """

    name: ClassVar[str]
    weight: ClassVar[str]
    params: ClassVar[tuple[str, ...]]
    #: The empty view: a critic that declares ``params`` names its own (defining one without fails).
    view: ClassVar[type[CriticParams]] = CriticParams
    #: Whether the term scores ``TickContext.psi_W`` (the frontier Psi); the planner samples it only then.
    uses_frontier_psi: ClassVar[bool] = False

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        unknown = [p for p in cls.params if p not in PlannerParams.model_fields]
        if unknown:
            raise TypeError(f"critic {cls.__name__} declares unknown PlannerParams fields {unknown}")
        if cls.weight not in cls.params:
            raise TypeError(f"critic {cls.__name__} must declare its weight {cls.weight!r} among its params")
        unread = [p for p in cls.params if p not in cls.view.names()]
        if unread:
            raise TypeError(f"critic {cls.__name__} declares params its view {cls.view.__name__} lacks: {unread}")
        readable = set(PlannerParams.model_fields) | {
            n for n, member in vars(PlannerParams).items() if isinstance(member, property)
        }
        foreign = [n for n in cls.view.names() if n not in readable]
        if foreign:
            raise TypeError(f"view {cls.view.__name__} of critic {cls.__name__} names no PlannerParams field: {foreign}")

    @abstractmethod
    def score(self, ctx: TickContext) -> np.ndarray:
        """``(N,)`` weighted cost of every candidate (finite; 0 where the term does not apply)."""

    def extras(self, ctx: TickContext, best: int) -> dict[str, float]:
        """Unweighted values of the term at the chosen candidate ``best`` for ``PlanResult.extras``."""
        return {}

    def psi_W(self, ctx: TickContext) -> np.ndarray | None:
        """``(P, T, 2)`` [m] the hypothetical humans this term scored, when not ``ctx.psi_W`` (None)."""
        return None

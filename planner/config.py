"""Validated, frozen parameters of the peek-and-pass planner.

One pydantic model holds every tunable of the planner of Sharma & How, "Look
Before You Leap: Socially Acceptable High-Speed Ground Robot Navigation in
Crowded Hallways": the cost weights ``c1, c2, c3`` of
``J = c1 ||x(t_f) - x_g||^2 + c2 p_coll + c3 rho``, the risk parameters
``alpha_peek, eps_peek`` of ``rho = max(0, CVaR_alpha_peek(Psi) - eps_peek)``
(CVaR as in Rockafellar & Uryasev 2000; Majumdar & Pavone 2020 for risk in
robotics), the hypothetical-human model, the motion-primitive set, the robot
limits and the predictor. Operators change some of them live (the dashboard
PATCHes them between ticks), so the model refuses anything that is not a
number (``True`` or ``"1"`` for a weight), not finite or out of range with an
error that names the field. Every numeric field has a lower and an upper bound
(the dashboard's slider ranges come from them); the upper bounds are wide
enough for every configuration in use: ``nopeek`` runs with ``c3 = 1e4``, and
the R1 sweep scales the default ``c1`` and ``c3`` by up to 100.

How the defaults were chosen is written down in docs/PLANNER.md.
"""

from __future__ import annotations

from typing import Any, Literal, get_origin

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator, model_validator
from pydantic_core import PydanticCustomError

from planner.state import validated_changes


class PlannerParams(BaseModel):
    """Every parameter of the peek-and-pass planner (SI units).

    Attributes are grouped as: cost weights and risk, hypothetical humans
    (Psi), horizon and primitives, robot limits, prediction, mapping.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    # -- cost weights and risk ------------------------------------------------
    c1: float = Field(
        default=1.0,
        ge=0.0,
        le=1.0e3,
        description="weight of the goal term: goal_linear_gain_m times the distance to the (local) goal, "
        "or the squared distance when the gain is None",
    )
    c2: float = Field(default=30.0, ge=0.0, le=1.0e4, description="weight of the collision probability p_coll")
    c3: float = Field(default=200.0, ge=0.0, le=1.0e5, description="weight of the unseen-human risk rho")
    c_contact: float = Field(
        default=1.0e3,
        ge=0.0,
        le=1.0e6,
        description="weight of the chance of body contact with a tracked human (on top of c2 p_coll): "
        "large, so that progress towards the goal does not pay for a likely collision",
    )
    alpha_contact: float = Field(
        default=1.0,
        gt=0.0,
        le=1.0,
        description="CVaR level of the contact term (1: the fraction of a human's samples that touch the robot)",
    )
    c_heading: float = Field(
        default=50.0,
        ge=0.0,
        le=1.0e4,
        description="weight of max(0, -cos(heading error to the goal)) at the end of the horizon",
    )
    c_failsafe_speed: float = Field(
        default=0.0,
        ge=0.0,
        le=1.0e4,
        description="weight of the speed the fail-safe's travel-time field would withhold along a candidate's "
        "first 1.5 s (mean of 1 - v_ok / v_max; 0 with the fail-safe off; docs/PLANNER.md, Fail-safe speed term)",
    )
    alpha_coll: float = Field(default=0.2, gt=0.0, le=1.0, description="CVaR level over a human's predicted samples")
    alpha_peek: float = Field(default=0.2, gt=0.0, le=1.0, description="CVaR level over the hypothetical humans Psi")
    eps_peek: float = Field(default=0.02, ge=0.0, le=1.0, description="tolerated unseen-human risk before rho counts")
    local_goal_m: float = Field(
        default=12.0, gt=0.0, le=100.0, description="the goal is pulled to at most this distance from the robot [m]"
    )
    goal_linear_gain_m: float | None = Field(
        default=24.0,
        gt=0.0,
        le=200.0,
        description="the goal term is c1 * gain * distance (None: c1 * distance^2, the paper's form), so the "
        "pull towards the goal does not fade in its last metres; 2 * local_goal_m matches the squared "
        "form's slope at the pull distance [m]",
    )

    # -- hypothetical humans (Psi) --------------------------------------------
    psi_samples: int = Field(default=256, ge=1, le=8192, description="hypothetical humans sampled per tick")
    human_top_speed_mps: float = Field(default=1.5, gt=0.0, le=10.0, description="top speed of a hypothetical human [m/s]")
    psi_min_speed_fraction: float = Field(
        default=0.3, ge=0.0, le=1.0, description="hypothetical speeds are uniform in [fraction, 1] x top speed"
    )
    psi_spread_rad: float = Field(
        default=1.0, ge=0.0, le=1.5707963267948966, description="half-angle of hypothetical headings about the inward normal [rad]"
    )
    psi_time_constant_s: float = Field(
        default=1.0, gt=0.0, le=60.0, description="a conflict at time t weighs exp(-t / this): later ones leave time to react [s]"
    )
    human_radius_m: float = Field(default=0.25, gt=0.0, le=1.0, description="body radius of a hypothetical human [m]")
    psi_toward_eye_fraction: float = Field(
        default=0.5,
        ge=0.0,
        le=1.0,
        description="visibility-aware rho: share of the hidden hypothetical humans that walk towards the robot "
        "(the others towards their nearest seen cell)",
    )
    reaction_time_s: float = Field(
        default=0.3, ge=0.0, le=5.0, description="visibility-aware rho: time from seeing a human to braking [s]"
    )
    reveal_check_steps: int = Field(
        default=5, ge=1, le=50, description="visibility-aware rho: a candidate's footprint is checked every this many steps"
    )
    footprint_lidar_range_m: float = Field(
        default=8.0, gt=0.0, le=50.0, description="visibility-aware rho: range of the modelled 360 deg laser [m]"
    )
    footprint_camera_range_m: float = Field(
        default=12.0, gt=0.0, le=50.0, description="visibility-aware rho: range of the modelled forward and backward cameras [m]"
    )
    footprint_camera_half_fov_rad: float = Field(
        default=0.7592182246175333,
        gt=0.0,
        le=1.5707963267948966,
        description="visibility-aware rho: half the field of view of each modelled camera [rad] (43.5 deg)",
    )

    # -- fail-safe against people from unseen space (planner.failsafe) --------
    failsafe: int = Field(
        default=1,
        ge=0,
        le=1,
        description="1: every candidate must be admissible (its one-tick-then-brake contingency keeps ahead "
        "of every hidden person and clear of walls; docs/PLANNER.md, Fail-safe), else the stored "
        "contingency runs; 0: no such test",
    )
    hidden_speed_bound_mps: float = Field(
        default=1.5, gt=0.0, le=10.0, description="fail-safe: top speed of a person hidden in unseen space [m/s]"
    )
    failsafe_emerged_hold_s: float = Field(
        default=2.0,
        ge=0.0,
        le=30.0,
        description="fail-safe: a human first seen, or seen again after 0.5 s hidden, stays a source at its "
        "observed position this long [s]",
    )
    actuation_latency_s: float = Field(
        default=0.1,
        ge=0.0,
        le=1.0,
        description="fail-safe: time from a brake command to braking; contingencies brake after 0 and after "
        "this (rounded up to a quarter of dt_s) [s]",
    )
    failsafe_resolution_m: float = Field(
        default=0.1, ge=0.02, le=0.5, description="fail-safe: cell size of the travel-time field [m]"
    )
    failsafe_budget_ms: float = Field(
        default=0.0,
        ge=0.0,
        le=1000.0,
        description="fail-safe: CPU time the test may take per tick before the stored contingency runs "
        "instead [ms] (0: no budget, for reproducible simulated runs)",
    )

    # -- horizon and motion primitives ---------------------------------------
    horizon_s: float = Field(default=3.0, gt=0.0, le=10.0, description="planning horizon [s]")
    dt_s: float = Field(default=0.1, gt=0.0, le=1.0, description="rollout and prediction step [s]")
    primitive_duration_s: float = Field(default=1.0, gt=0.0, le=10.0, description="how long one (v, omega) target is held [s]")
    first_speed_levels: int = Field(default=5, ge=2, le=20, description="speed targets of the first primitive, 0..v_max")
    first_turn_levels: int = Field(default=7, ge=1, le=31, description="turn-rate targets of the first primitive (odd: includes 0)")
    branch_speed_levels: int = Field(default=3, ge=1, le=9, description="speed changes of each later primitive")
    branch_turn_levels: int = Field(default=5, ge=1, le=15, description="turn-rate targets of each later primitive")

    # -- robot limits ---------------------------------------------------------
    v_max_mps: float | None = Field(
        default=None, gt=0.0, le=10.0, description="top speed; None uses the observation's profile (the lower of the two wins)"
    )
    a_max_mps2: float = Field(default=2.0, gt=0.0, le=10.0, description="acceleration limit [m/s^2]")
    a_brake_mps2: float = Field(default=2.0, gt=0.0, le=10.0, description="braking limit [m/s^2]")
    omega_max_radps: float = Field(default=1.2, gt=0.0, le=10.0, description="turn-rate limit [rad/s]")
    omega_acc_max_radps2: float = Field(default=4.0, gt=0.0, le=30.0, description="turn-rate acceleration limit [rad/s^2]")

    # -- prediction -----------------------------------------------------------
    predictor: Literal["cv", "sgan", "resmix"] = Field(
        default="cv", description="human predictor: cv (CVM-S), sgan (Social GAN) or resmix (learned residual over cv)"
    )
    rear_model: Literal["none", "yield"] = Field(
        default="none",
        description="prediction of humans closing in on the robot from behind: none (as the predictor says) "
        "or yield (they slow or swerve to keep their clearance, fitted to ETH/UCY; planner.prediction.rear_yield)",
    )
    cv_lateral_sigma_cap_mps: float | None = Field(
        default=0.15,
        gt=0.0,
        le=5.0,
        description="cap on the sideways velocity spread of the cv predictor's heading noise [m/s] "
        "(None: plain CVM-S, whose spread grows with the walker's speed)",
    )
    cv_speed_sigma_cap_mps: float | None = Field(
        default=0.15, gt=0.0, le=5.0, description="cap on the std of the cv predictor's sampled speed [m/s] (None: no cap)"
    )
    prediction_samples: int = Field(default=20, ge=1, le=256, description="samples per tracked human")
    human_band_m: float = Field(
        default=0.8,
        ge=0.0,
        le=3.0,
        description="soft band beyond body contact where a tracked human's collision loss decays to 0 [m]; "
        "wider than the 0.5 m personal space so the robot keeps out of it",
    )
    human_band_speed_floor: float = Field(
        default=0.2,
        ge=0.0,
        le=1.0,
        description="the tracked-human band weighs max(floor, v / v_max) at each step (contact always weighs 1); "
        "1 gives the unweighted band",
    )
    human_band_speed_power: float = Field(
        default=2.0,
        ge=0.5,
        le=4.0,
        description="the robot's share of the band weight is (v / v_max) ** this",
    )
    human_band_walking_mps: float = Field(
        default=0.5,
        gt=0.0,
        le=5.0,
        description="a tracked human moving at least this fast keeps the full band, whatever the robot's speed [m/s]",
    )
    psi_band_m: float = Field(
        default=0.3, ge=0.0, le=3.0, description="soft band beyond contact for hypothetical humans [m]"
    )

    # -- mapping ---------------------------------------------------------------
    costmap_resolution_m: float = Field(default=0.05, gt=0.005, le=0.5, description="local costmap cell size [m]")
    inflation_m: float = Field(default=0.4, ge=0.0, le=3.0, description="width of the decaying band around obstacles [m]")
    inflation_peak: float = Field(default=0.5, ge=0.0, le=1.0, description="band cost right next to the lethal zone")
    seed: int = Field(default=0, ge=0, le=2**63 - 1, description="base seed of the per-tick sampling")

    @field_validator("*", mode="before")
    @classmethod
    def _numbers_only(cls, value: Any, info: ValidationInfo) -> Any:
        """A bool or a string is not a number here (lax pydantic would take True as 1.0)."""
        name = info.field_name
        if isinstance(value, bool | str) and name is not None:
            if get_origin(cls.model_fields[name].annotation) is not Literal:
                raise PydanticCustomError(
                    "number_type", "Input should be a number, not {kind}", {"kind": type(value).__name__}
                )
        return value

    @model_validator(mode="after")
    def _check_horizon(self) -> PlannerParams:
        steps = self.horizon_s / self.dt_s
        if abs(steps - round(steps)) > 1e-6:
            raise ValueError(f"horizon_s ({self.horizon_s}) must be a whole number of dt_s ({self.dt_s})")
        per = self.primitive_duration_s / self.dt_s
        if abs(per - round(per)) > 1e-6 or self.primitive_duration_s > self.horizon_s:
            raise ValueError(
                f"primitive_duration_s ({self.primitive_duration_s}) must be a whole number of dt_s "
                f"and not longer than horizon_s ({self.horizon_s})"
            )
        return self

    @property
    def horizon_steps(self) -> int:
        """Number of rollout steps T."""
        return int(round(self.horizon_s / self.dt_s))

    @property
    def steps_per_primitive(self) -> int:
        """Rollout steps per primitive."""
        return int(round(self.primitive_duration_s / self.dt_s))

    def with_changes(self, changes: dict[str, object]) -> PlannerParams:
        """A validated copy with ``changes`` applied.

        Raises: pydantic.ValidationError naming the offending field.
        """
        return validated_changes(self, changes)


#: c3 of the paper's "peek-off" variant: unseen-space risk above eps is never worth taking.
NOPEEK_C3 = 1.0e4

"""PlannerParams: validated, frozen, refuses bad values naming the field."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from planner.config import PlannerParams


def test_defaults_are_valid_and_meet_the_issue_minimums() -> None:
    p = PlannerParams()
    assert p.horizon_s >= 3.0
    assert p.horizon_steps == round(p.horizon_s / p.dt_s)
    assert 0.0 < p.alpha_peek <= 1.0 and 0.0 < p.alpha_coll <= 1.0


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("alpha_peek", 0.0),
        ("alpha_peek", 1.5),
        ("alpha_coll", -0.1),
        ("eps_peek", -0.01),
        ("c1", -1.0),
        ("c2", -1.0),
        ("c3", -1.0),
        ("c3", math.nan),
        ("human_top_speed_mps", math.inf),
        ("psi_samples", 0),
        ("predictor", "oracle"),
        ("horizon_s", 3.05),
    ],
)
def test_bad_values_are_refused_naming_the_field(field: str, value: object) -> None:
    with pytest.raises(ValidationError) as err:
        PlannerParams.model_validate({field: value})
    assert field in str(err.value)


def test_unknown_fields_are_refused() -> None:
    with pytest.raises(ValidationError, match="alpha_pek"):
        PlannerParams.model_validate({"alpha_pek": 0.3})


def test_params_are_frozen() -> None:
    p = PlannerParams()
    with pytest.raises(ValidationError):
        p.c3 = 1.0  # type: ignore[misc]


def test_with_changes_returns_a_validated_copy() -> None:
    p = PlannerParams()
    q = p.with_changes({"alpha_peek": 0.5, "eps_peek": 0.1})
    assert (q.alpha_peek, q.eps_peek) == (0.5, 0.1)
    assert p.alpha_peek != 0.5
    with pytest.raises(ValidationError, match="eps_peek"):
        p.with_changes({"eps_peek": math.nan})


@pytest.mark.parametrize(
    ("field", "value"),
    [("alpha_peek", True), ("c1", False), ("c3", "1"), ("psi_samples", "256"), ("eps_peek", "0.1")],
)
def test_bools_and_strings_are_not_numbers(field: str, value: object) -> None:
    with pytest.raises(ValidationError) as err:
        PlannerParams().with_changes({field: value})
    assert err.value.errors()[0]["loc"] == (field,)
    assert err.value.errors()[0]["type"] == "number_type"


@pytest.mark.parametrize("field", ["c1", "c2", "c3", "c_contact", "c_heading", "eps_peek", "seed"])
def test_huge_values_are_refused(field: str) -> None:
    value: object = 10**30 if field == "seed" else 1e308
    with pytest.raises(ValidationError) as err:
        PlannerParams.model_validate({field: value})
    assert err.value.errors()[0]["loc"] == (field,)


def test_every_numeric_field_has_both_bounds_in_the_schema() -> None:
    unbounded = []
    for name, prop in PlannerParams.model_json_schema()["properties"].items():
        options = prop.get("anyOf", [prop])
        numeric = [o for o in options if o.get("type") in ("number", "integer")]
        for option in numeric:
            low = "minimum" in option or "exclusiveMinimum" in option
            high = "maximum" in option or "exclusiveMaximum" in option
            if not (low and high):
                unbounded.append(name)
    assert unbounded == []


def test_configurations_in_use_still_validate() -> None:
    from experiments.sweeps.figures import LANED_SCALES, VARY_CHOICES, exploration_weights
    from planner.config import NOPEEK_C3
    from planner.registry import PLANNERS, make_planner

    p = PlannerParams()
    assert PlannerParams(c3=NOPEEK_C3).c3 == NOPEEK_C3
    for scale in LANED_SCALES:
        for vary in VARY_CHOICES:
            p.with_changes(dict(exploration_weights(scale, p.c1, p.c3, vary)))
    for name in PLANNERS:
        make_planner(name)
    # Python callers keep the lax numbers they had: numpy scalars, integral floats for counts.
    lax = {"c1": np.float64(2.0), "psi_samples": np.int64(64), "first_turn_levels": 7.0}
    assert PlannerParams.model_validate(lax).psi_samples == 64

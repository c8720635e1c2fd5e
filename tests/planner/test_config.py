"""PlannerParams: validated, frozen, refuses bad values naming the field."""

from __future__ import annotations

import math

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

"""The dataclass parameters of follow and the baselines refuse out-of-range numbers by one rule
(``planner.state.check_numbers``), naming the field and its value."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest

from planner.baselines.cadrl import CadrlParams
from planner.baselines.hateb import HatebParams
from planner.baselines.psmm import PsmmParams
from planner.follow import FollowParams
from planner.state import check_numbers


@dataclass(frozen=True)
class _Params:
    rate: float = 1.0
    gap: float = 0.0
    share: float = 0.5
    seed: int = -3
    enabled: bool = False
    name: str = "x"


def test_each_field_is_checked_by_its_rule_and_others_are_left_alone() -> None:
    check_numbers(_Params(), zero_ok={"gap"}, fractions={"share"}, skip={"seed"})
    for changes, message in (
        ({"rate": 0.0}, "rate must be > 0, got 0.0"),
        ({"rate": math.nan}, "rate must be > 0, got nan"),
        ({"gap": -0.1}, "gap must be >= 0, got -0.1"),
        ({"share": 1.5}, r"share must be in \[0, 1\], got 1.5"),
    ):
        with pytest.raises(ValueError, match=message):
            check_numbers(_Params(**changes), zero_ok={"gap"}, fractions={"share"}, skip={"seed"})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="seed must be >= 0, got -3"):
        check_numbers(_Params(), zero_ok=True)


@pytest.mark.parametrize(
    ("make", "field", "bad", "edge"),
    [
        (FollowParams, "standoff_m", -0.1, 0.0),
        (HatebParams, "lookahead_m", 0.0, 0.1),
        (PsmmParams, "front_stretch", -0.1, 0.0),
        (PsmmParams, "anisotropy", 1.1, 1.0),
        (CadrlParams, "dt_s", 0.0, 0.05),
    ],
)
def test_the_planners_params_refuse_a_bad_number_by_name(make: type, field: str, bad: float, edge: float) -> None:
    make(**{field: edge})
    with pytest.raises(ValueError, match=f"{field} must be"):
        make(**{field: bad})


def test_the_checks_the_callers_keep_still_hold() -> None:
    CadrlParams(seed=0, epsilon=0.0)
    with pytest.raises(ValueError, match="gamma"):
        CadrlParams(gamma=1.0)
    with pytest.raises(ValueError, match="dt_min_s must be below dt_max_s"):
        HatebParams(dt_min_s=1.0, dt_max_s=0.5)

"""Tuning grids: ranges, seed range, validation naming the field, episode configs."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from experiments.tuning.grid import ParamRange, TuningSpec, overrides_from, time_limit_s


def _spec(**kw: object) -> TuningSpec:
    base: dict[str, object] = {"scenario": "overtake", "ranges": [{"name": "alpha_peek", "lo": 0.1, "hi": 0.5, "n": 2}],
                               "seeds": [0]}
    base.update(kw)
    return TuningSpec.model_validate(base)


def test_a_range_has_n_evenly_spaced_values_with_both_ends() -> None:
    assert ParamRange.parse("eps_peek=0:0.1:5").values == (0.0, 0.025, 0.05, 0.075, 0.1)
    assert ParamRange.parse("alpha_peek=0.05:0.5:6").values == (0.05, 0.14, 0.23, 0.32, 0.41, 0.5)
    assert ParamRange.parse("c3=200:200:1").values == (200.0,)


@pytest.mark.parametrize("text", ["alpha_peek", "alpha_peek=0.1:0.5", "alpha_peek=0.5:0.1:3", "alpha_peek=0.1:0.5:0",
                                  "alpha_peek=0.1:0.1:3", "alpha_peek=a:0.5:2", "alpha_peek=0.1:0.5:1"])
def test_bad_range_text_is_refused(text: str) -> None:
    with pytest.raises(ValueError):
        ParamRange.parse(text)


def test_settings_are_the_product_first_range_slowest_then_seeds_then_speeds() -> None:
    spec = _spec(ranges=[{"name": "alpha_peek", "lo": 0.1, "hi": 0.5, "n": 2},
                         {"name": "eps_peek", "lo": 0.0, "hi": 0.1, "n": 2}],
                 seeds=[3, 4], human_speeds_mps=[0.5, 1.0])
    assert spec.settings == [{"alpha_peek": 0.1, "eps_peek": 0.0}, {"alpha_peek": 0.1, "eps_peek": 0.1},
                             {"alpha_peek": 0.5, "eps_peek": 0.0}, {"alpha_peek": 0.5, "eps_peek": 0.1}]
    configs = spec.configs()
    assert spec.episode_count == len(configs) == 16
    assert [(c.seed, c.human_speed_mps) for _, c in configs[:4]] == [(3, 0.5), (3, 1.0), (4, 0.5), (4, 1.0)]
    assert len({c.key for _, c in configs}) == 16


def test_other_parameters_keep_the_live_values_and_the_varied_one_wins() -> None:
    spec = _spec(base_params={"c3": 150.0, "alpha_peek": 0.9})
    _, config = spec.configs()[0]
    assert config.params == {"alpha_peek": 0.1, "c3": 150.0}


def test_only_numeric_live_values_that_differ_from_the_defaults_are_carried() -> None:
    live = {"c1": 1.0, "c3": 150.0, "flag": True, "goal_linear_gain_m": None, "alpha_peek": 0.2}
    defaults = {"c1": 1.0, "c3": 200.0, "flag": False, "goal_linear_gain_m": 24.0, "alpha_peek": 0.2}
    assert overrides_from(live, defaults) == {"c3": 150.0}


@pytest.mark.parametrize("seeds", [[1000], [0, 5000], [-1]])
def test_seeds_from_1000_up_are_kept_for_evaluation(seeds: list[int]) -> None:
    with pytest.raises(ValidationError) as info:
        _spec(seeds=seeds)
    assert info.value.errors()[0]["loc"] == ("seeds",)
    assert "1000" in str(info.value)


def test_a_range_outside_the_planner_model_names_the_range_end_and_the_parameter() -> None:
    with pytest.raises(ValidationError) as info:
        _spec(ranges=[{"name": "alpha_peek", "lo": 0.1, "hi": 2.0, "n": 3}])
    assert info.value.errors()[0]["loc"] == ("ranges",)
    assert "ranges[0].hi (alpha_peek=2)" in str(info.value)
    with pytest.raises(ValidationError) as info:
        _spec(base_params={"c3": -1.0})
    assert info.value.errors()[0]["loc"] == ("base_params",)


def test_an_unknown_parameter_scenario_or_planner_is_named() -> None:
    with pytest.raises(ValidationError, match="speediness"):
        _spec(ranges=[{"name": "speediness", "lo": 0.1, "hi": 0.5, "n": 2}])
    with pytest.raises(ValidationError) as info:
        _spec(scenario="moon")
    assert info.value.errors()[0]["loc"] == ("scenario",)
    with pytest.raises(ValidationError) as info:
        _spec(planner="warp")
    assert info.value.errors()[0]["loc"] == ("planner",)


def test_walker_speeds_are_bounded_and_the_grid_size_is_capped() -> None:
    with pytest.raises(ValidationError) as info:
        _spec(human_speeds_mps=[4.0])
    assert info.value.errors()[0]["loc"] == ("human_speeds_mps",)
    with pytest.raises(ValidationError, match="at most"):
        _spec(ranges=[{"name": "alpha_peek", "lo": 0.1, "hi": 0.5, "n": 50},
                      {"name": "eps_peek", "lo": 0.0, "hi": 0.1, "n": 50}], seeds=[0, 1, 2])


def test_the_time_limit_is_the_configs_or_the_scenarios_for_that_walker_speed() -> None:
    (_, fixed), *_ = _spec(max_time_s=5.0).configs()
    assert time_limit_s(fixed) == 5.0
    slow = _spec(human_speeds_mps=[0.25]).configs()[0][1]
    fast = _spec(human_speeds_mps=[1.0]).configs()[0][1]
    assert time_limit_s(slow) > time_limit_s(fast) > 0

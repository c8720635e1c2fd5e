"""The golden set: refactors keep the recorded behaviour (``peekpass golden check``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from experiments import golden


@pytest.fixture(scope="module")
def recorded() -> golden.OpenLoop:
    return golden.load_open_loop()


def test_the_peek_planner_reproduces_the_recorded_open_loop_costs_and_commands(recorded: golden.OpenLoop) -> None:
    now = golden.open_loop(golden.load_observations())
    assert golden.compare_open_loop(recorded, now) == []
    assert recorded.commands.shape == (golden.OPEN_LOOP_TICKS, 2)


def test_the_twelve_golden_episodes_are_identical() -> None:
    import json

    expected = json.loads((golden.DEFAULT_DIR / golden.EPISODES_FILE).read_text())
    assert len(expected) == len(golden.EPISODE_PLANNERS) * len(golden.EPISODE_SCENARIOS)
    assert golden.compare_episodes(expected, golden.pinned_episode_metrics()) == []


def test_the_episodes_child_process_runs_on_the_pinned_kernels() -> None:
    """numpy without its AVX-512 loops, OpenBLAS (numpy's and scipy's) on Haswell kernels and one
    thread: what the child that runs the golden episodes reports of itself."""
    import json
    import os
    import subprocess
    import sys

    code = (
        "import json, numpy, scipy.linalg, threadpoolctl; "
        "from numpy._core._multiarray_umath import __cpu_features__ as f, __cpu_dispatch__ as d; "
        "print(json.dumps({'simd': [x for x in d if f[x]], 'blas': [(i['architecture'], i['num_threads']) "
        "for i in threadpoolctl.threadpool_info() if i['internal_api'] == 'openblas']}))"
    )
    report = json.loads(subprocess.run([sys.executable, "-c", code], env={**os.environ, **golden.PINNED_DISPATCH},
                                       capture_output=True, text=True, check=True, timeout=120).stdout)
    assert report["blas"] and all(arch == "Haswell" and threads == 1 for arch, threads in report["blas"])
    assert len(report["blas"]) == 2  # numpy's OpenBLAS and scipy's
    assert not {"X86_V4", "AVX512_ICL", "AVX512_SPR"} & set(report["simd"])


def test_a_cost_moved_beyond_the_tolerance_or_a_changed_command_is_reported(recorded: golden.OpenLoop) -> None:
    terms = dict(recorded.terms)
    rho = terms["rho"].copy()
    tick, cand = np.argwhere(np.isfinite(rho) & (rho != 0.0))[0] if np.any(np.isfinite(rho) & (rho != 0.0)) else (0, 0)
    rho[tick, cand] = rho[tick, cand] * (1 + 1e-6) + 1e-12
    terms["rho"] = rho
    commands = recorded.commands.copy()
    commands[7, 0] += 1e-12
    changed = dataclasses.replace(recorded, terms=terms, commands=commands)
    problems = golden.compare_open_loop(recorded, changed)
    assert len(problems) == 2
    assert problems[0].startswith("term rho") and "ticks [7]" in problems[1]
    within = dataclasses.replace(recorded, terms={**recorded.terms, "goal": recorded.terms["goal"] * (1 + 1e-12)})
    assert golden.compare_open_loop(recorded, within) == []


def test_observations_round_trip_through_plain_data() -> None:
    obs = golden.load_observations()[:3]
    again = [golden.observation_from_plain(golden.observation_to_plain(o)) for o in obs]
    for a, b in zip(obs, again, strict=True):
        assert a.time_s == b.time_s and a.robot == b.robot and len(a.tracks) == len(b.tracks)
        assert np.array_equal(a.visible, b.visible)


@pytest.mark.parametrize("planner", ["peek", "psmm"])
def test_a_one_ulp_nudge_of_the_robot_moves_the_commands_by_about_as_little(planner: str) -> None:
    """peek and PSMM are well conditioned: a 1e-12 m shift of the robot moves no command by 1e-9.

    (HATEB is not: docs/BASELINES.md, "Numerical conditioning", has its figures.)
    """
    observations = golden.load_observations(golden.DEFAULT_DIR)[:60]
    s = golden.sensitivity(planner, observations)
    assert s.ticks == 60
    assert s.max_dv_mps < 1e-9 and s.max_domega_radps < 1e-9
    assert s.ticks_moved == 0

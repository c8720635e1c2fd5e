"""The compiled pair kernels give the numpy reference's values, and the planner its choices with either."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from planner import closest_approach
from planner.critics.visibility_rho import reveal as reveal_risk
from planner.fast import base as kernels
from planner.fast import closest_approach as fast_closest_approach
from planner.fast.critics.visibility_rho import reveal as fast_reveal_risk


def _pairs(seed: int, a: int = 37, b: int = 53, t: int = 30) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    cx, cy = (rng.random((a, t), dtype=np.float32) * 4.0 for _ in range(2))
    ox, oy = (rng.random((b, t), dtype=np.float32) * 4.0 for _ in range(2))
    w = rng.random((a, t), dtype=np.float32)
    ci, oi = np.nonzero(rng.random((a, b)) < 0.4)
    return cx, cy, ox, oy, w, ci.astype(np.int64), oi.astype(np.int64)


@pytest.mark.skipif(kernels.BACKEND != "numba", reason="numba is not the selected backend")
@pytest.mark.parametrize("band_m", [0.3, 0.0])
def test_compiled_kernels_match_the_numpy_reference(band_m: float) -> None:
    cx, cy, ox, oy, w, ci, oi = _pairs(0)
    ref = closest_approach.weighted_max_numpy(cx, cy, ox, oy, w, ci, oi, 0.6, band_m, np.zeros((37, 53), np.float32))
    got = fast_closest_approach.weighted_max(cx, cy, ox, oy, w, ci, oi, 0.6, band_m, np.zeros((37, 53), np.float32))
    assert (ref > 0).sum() > 50  # the test exercises conflicts, not just zeros
    np.testing.assert_allclose(got, ref, rtol=1e-6, atol=1e-7)
    ref_steps, ref_last = reveal_risk.pair_steps_numpy(cx, cy, ox, oy, w, ci, oi, 0.6, band_m)
    steps, last = fast_reveal_risk.pair_steps(cx, cy, ox, oy, w, ci, oi, 0.6, band_m)
    np.testing.assert_allclose(steps, ref_steps, rtol=1e-6, atol=1e-7)
    np.testing.assert_array_equal(last, ref_last)
    cutoff = np.random.default_rng(1).uniform(0.0, 32.0, size=ci.size)
    np.testing.assert_allclose(fast_reveal_risk.capped_max(steps, cutoff), reveal_risk.capped_max_numpy(ref_steps, cutoff), rtol=1e-6, atol=1e-7)


_SCRIPT = """
import json, numpy as np
from bench.scenes import standard_scene
from planner.registry import make_planner
from planner.state import Observation
rng = np.random.default_rng(0)
out = []
for name, failsafe in (("peek", 1), ("nopeek", 1), ("peek", 0), ("nopeek", 0)):
    # Without the fail-safe too: it admits no candidate in the benchmark scene, so no critic scores any.
    planner = make_planner(name, failsafe=failsafe)
    for k in range(4):
        scene = standard_scene(20, rng, 0.1 * k)
        result = planner.plan(Observation(**{**scene.__dict__, "time_s": 0.1 * k}))
        out.append([result.command.v_mps, result.command.omega_radps, planner.last_terms["total"].tolist()])
print(json.dumps(out))
"""


def _run(backend: str) -> list:
    import json
    import os

    env = {**os.environ, "PEEKPASS_KERNELS": backend}
    done = subprocess.run([sys.executable, "-c", _SCRIPT], env=env, capture_output=True, text=True, timeout=300, check=True)
    return json.loads(done.stdout)


@pytest.mark.skipif(kernels.BACKEND != "numba", reason="numba is not the selected backend")
def test_the_planner_chooses_the_same_command_with_either_backend() -> None:
    fast, ref = _run("numba"), _run("numpy")
    assert len(fast) == len(ref) == 16
    for (v, w, total), (v_ref, w_ref, total_ref) in zip(fast, ref, strict=True):
        assert (v, w) == (v_ref, w_ref)
        np.testing.assert_allclose(total, total_ref, rtol=1e-6, atol=1e-6)

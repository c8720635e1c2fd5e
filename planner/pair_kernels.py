"""Compiled loops over (candidate, trajectory) pairs, with the numpy reference beside each.

The weighted collision losses of the observed-human and unseen-space critics
(``planner.closest_approach``, ``planner.reveal_risk``) gather, for every
close pair, the two trajectories step by step and reduce a distance kernel
over time. In numpy every stage is a temporary ``(pairs, T)`` array; the
numba versions here fuse gather, kernel, weight and reduction into one loop
with no temporaries. Both give the same values (float32 arithmetic in the same
order up to rounding; ``tests/planner/test_pair_kernels.py`` checks them
against each other).

``PEEKPASS_KERNELS=numpy`` in the environment, read once at import, selects
the numpy reference (also used when numba cannot be imported).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

import numpy as np

try:  # pragma: no cover - numba is a declared dependency; the fallback keeps the planner importable
    import numba
except ImportError:  # pragma: no cover
    numba = None  # type: ignore[assignment]

#: ``"numba"`` or ``"numpy"``: which implementation the planner calls.
BACKEND = "numpy" if numba is None or os.environ.get("PEEKPASS_KERNELS", "").lower() == "numpy" else "numba"


def fast() -> bool:
    """Whether the fast path runs (compiled kernels, pruned pairs, cached rollouts); else the numpy reference."""
    return BACKEND == "numba"


@contextlib.contextmanager
def backend(name: str) -> Iterator[None]:
    """Run the planner with ``name`` (``"numba"``: the fast path, ``"numpy"``: the reference) inside the block.

    For the equality tests and the benchmark's same-run reference, which time
    and compare both paths in one process; the planner itself never switches.

    Raises:
        ValueError: ``name`` is not a backend, or numba is not importable for ``"numba"``.
    """
    global BACKEND
    if name not in ("numba", "numpy") or (name == "numba" and numba is None):
        raise ValueError(f"unknown or unavailable kernel backend {name!r} (numba, numpy)")
    old, BACKEND = BACKEND, name
    try:
        yield
    finally:
        BACKEND = old


def kernel_numpy(d2: np.ndarray, contact_m: float, band_m: float) -> np.ndarray:
    """Collision loss of a squared centre distance: 1 at contact, decaying to 0 over ``band_m``."""
    if band_m <= 0.0:
        return (d2 < contact_m * contact_m).astype(d2.dtype)
    out = np.sqrt(d2)
    out *= -1.0 / band_m
    out += (contact_m + band_m) / band_m
    np.clip(out, 0.0, 1.0, out=out)
    out *= out
    return out


# -- weighted max over time of the listed pairs ------------------------------------------------
def weighted_max_numpy(
    cx: np.ndarray, cy: np.ndarray, ox: np.ndarray, oy: np.ndarray, w: np.ndarray,
    ci: np.ndarray, oi: np.ndarray, contact_m: float, band_m: float, out: np.ndarray, chunk: int = 16384,
) -> np.ndarray:
    """``out[ci, oi] = max_t w[ci, t] kernel(|c[ci, t] - o[oi, t]|)``; other entries untouched.

    Args:
        cx, cy: ``(A, T)`` float32 candidate coordinates [m]; ox, oy: ``(B, T)`` the others'.
        w: ``(A, T)`` float32 per-step weight of each candidate.
        ci, oi: ``(K,)`` int64 pairs to evaluate.
        contact_m, band_m: kernel geometry [m].
        out: ``(A, B)`` float32, written in place and returned.
    """
    for lo in range(0, ci.size, chunk):
        a, b = ci[lo : lo + chunk], oi[lo : lo + chunk]
        dx = cx[a]
        dx -= ox[b]
        dy = cy[a]
        dy -= oy[b]
        dx *= dx
        dy *= dy
        dx += dy
        val = kernel_numpy(dx, contact_m, band_m)
        val *= w[a]
        out[a, b] = val.max(axis=1)
    return out


# -- per-step loss of the listed pairs, and the last step with a loss --------------------------
def pair_steps_numpy(
    cx: np.ndarray, cy: np.ndarray, hx: np.ndarray, hy: np.ndarray, w: np.ndarray,
    ca: np.ndarray, pb: np.ndarray, contact_m: float, band_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """``(K, T)`` float32 ``w[ca, t] kernel(|c[ca, t] - h[pb, t]|)`` and ``(K,)`` its last positive step.

    Steps are numbered 1..T; a pair with no loss has last step 0.
    """
    dx, dy = cx[ca] - hx[pb], cy[ca] - hy[pb]
    dx *= dx
    dy *= dy
    dx += dy
    per_step = kernel_numpy(dx, contact_m, band_m)
    per_step *= w[ca]
    t_steps = per_step.shape[1]
    backwards = np.ascontiguousarray((per_step > 0.0)[:, ::-1])
    first_back = backwards.argmax(axis=1)
    last = np.where(backwards[np.arange(ca.size), first_back], t_steps - first_back, 0).astype(np.int64)
    return per_step, last


def capped_max_numpy(per_step: np.ndarray, cutoff: np.ndarray) -> np.ndarray:
    """``(K,)`` max of ``per_step[k, t]`` over steps ``t + 1 < cutoff[k]`` (steps numbered 1..T)."""
    steps = np.arange(1, per_step.shape[1] + 1)
    return np.asarray((per_step * (steps[None, :] < cutoff[:, None])).max(axis=1), dtype=np.float32)


if numba is not None:

    @numba.njit(cache=True, nogil=True, inline="always")
    def _kernel_at(d2, contact, band):  # type: ignore[no-untyped-def]
        """``kernel_numpy`` of one float32 squared distance, the same operations in the same order."""
        if band <= 0.0:
            return np.float32(1.0) if d2 < np.float32(contact * contact) else np.float32(0.0)
        if d2 >= np.float32((contact + band) * (contact + band)):
            return np.float32(0.0)
        v = np.float32((contact + band) / band) - np.sqrt(d2) * np.float32(1.0 / band)
        v = min(max(v, np.float32(0.0)), np.float32(1.0))
        return v * v

    @numba.njit(cache=True, nogil=True)
    def _weighted_max_numba(cx, cy, ox, oy, w, ci, oi, contact, band, out):  # type: ignore[no-untyped-def]
        for k in range(ci.size):
            a, b = ci[k], oi[k]
            best = np.float32(0.0)
            for t in range(cx.shape[1]):
                dx = cx[a, t] - ox[b, t]
                dy = cy[a, t] - oy[b, t]
                v = _kernel_at(dx * dx + dy * dy, contact, band) * w[a, t]
                if v > best:
                    best = v
            out[a, b] = best
        return out

    @numba.njit(cache=True, nogil=True)
    def _pair_steps_numba(cx, cy, hx, hy, w, ca, pb, contact, band):  # type: ignore[no-untyped-def]
        k_pairs, t_steps = ca.size, cx.shape[1]
        per_step = np.zeros((k_pairs, t_steps), dtype=np.float32)
        last = np.zeros(k_pairs, dtype=np.int64)
        for k in range(k_pairs):
            a, b = ca[k], pb[k]
            for t in range(t_steps):
                dx = cx[a, t] - hx[b, t]
                dy = cy[a, t] - hy[b, t]
                v = _kernel_at(dx * dx + dy * dy, contact, band) * w[a, t]
                per_step[k, t] = v
                if v > 0.0:
                    last[k] = t + 1
        return per_step, last

    @numba.njit(cache=True, nogil=True)
    def _capped_max_numba(per_step, cutoff):  # type: ignore[no-untyped-def]
        out = np.zeros(per_step.shape[0], dtype=np.float32)
        for k in range(per_step.shape[0]):
            best = np.float32(0.0)
            for t in range(per_step.shape[1]):
                if t + 1 >= cutoff[k]:
                    break
                if per_step[k, t] > best:
                    best = per_step[k, t]
            out[k] = best
        return out


def weighted_max(
    cx: np.ndarray, cy: np.ndarray, ox: np.ndarray, oy: np.ndarray, w: np.ndarray,
    ci: np.ndarray, oi: np.ndarray, contact_m: float, band_m: float, out: np.ndarray,
) -> np.ndarray:
    """``weighted_max_numpy`` by the selected backend (same arguments, float32 contiguous arrays)."""
    if BACKEND == "numba" and ci.size:
        return _weighted_max_numba(cx, cy, ox, oy, w, ci, oi, np.float32(contact_m), np.float32(band_m), out)
    return weighted_max_numpy(cx, cy, ox, oy, w, ci, oi, contact_m, band_m, out)


def pair_steps(
    cx: np.ndarray, cy: np.ndarray, hx: np.ndarray, hy: np.ndarray, w: np.ndarray,
    ca: np.ndarray, pb: np.ndarray, contact_m: float, band_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """``pair_steps_numpy`` by the selected backend."""
    if BACKEND == "numba":
        return _pair_steps_numba(cx, cy, hx, hy, w, ca, pb, np.float32(contact_m), np.float32(band_m))
    return pair_steps_numpy(cx, cy, hx, hy, w, ca, pb, contact_m, band_m)


def capped_max(per_step: np.ndarray, cutoff: np.ndarray) -> np.ndarray:
    """``capped_max_numpy`` by the selected backend."""
    if BACKEND == "numba":
        return _capped_max_numba(per_step, np.asarray(cutoff, dtype=np.float64))
    return capped_max_numpy(per_step, cutoff)


_warm = False


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel now, not inside the first timed tick."""
    global _warm
    if _warm:
        return
    _warm = True
    xy = np.zeros((1, 2), dtype=np.float32)
    pair = np.zeros(1, dtype=np.int64)
    weighted_max(xy, xy, xy, xy, xy, pair, pair, 0.5, 0.3, np.zeros((1, 1), dtype=np.float32))
    per_step, _ = pair_steps(xy, xy, xy, xy, xy, pair, pair, 0.5, 0.3)
    capped_max(per_step, np.ones(1))

"""The numba handle, the one compiled-or-numpy switch, and the loops the compiled modules share.

``PEEKPASS_KERNELS=numpy`` in the environment, read once at import, selects
the numpy references of the planner and of the simulator's crowd (also used
when numba cannot be imported). ``compiled()`` is the switch every domain
module asks; ``backend`` changes it inside a block (the equality tests and
the benchmark's same-run reference).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator

import numpy as np

try:  # pragma: no cover - numba is a declared dependency; the fallback keeps the planner importable
    import numba
except ImportError:  # pragma: no cover
    numba = None  # type: ignore[assignment]

#: The names ``backend`` accepts: the compiled loops, or the numpy references.
BACKENDS = ("numba", "numpy")
#: ``"numba"`` or ``"numpy"``: which implementation the planner and the crowd call.
BACKEND = "numpy" if numba is None or os.environ.get("PEEKPASS_KERNELS", "").lower() == "numpy" else "numba"


def compiled() -> bool:
    """Whether the fast path runs (compiled loops, pruned pairs, cached rollouts); else the numpy reference."""
    return BACKEND == "numba"


@contextlib.contextmanager
def backend(name: str) -> Iterator[None]:
    """Run with ``name`` (``"numba"``: the fast path, ``"numpy"``: the reference) inside the block.

    For the equality tests and the benchmark's same-run reference, which time
    and compare both paths in one process; the planner itself never switches.

    Raises:
        ValueError: ``name`` is not a backend, or numba is not importable for ``"numba"``.
    """
    global BACKEND
    if name not in BACKENDS or (name == "numba" and numba is None):
        raise ValueError(f"unknown or unavailable kernel backend {name!r} (numba, numpy)")
    old, BACKEND = BACKEND, name
    try:
        yield
    finally:
        BACKEND = old


if numba is not None:

    @numba.njit(cache=True, nogil=True)
    def block_sum(a, lo, n):  # type: ignore[no-untyped-def]
        """numpy's pairwise sum of ``a[lo:lo + n]`` for ``n <= 128``: one loop, or eight accumulators."""
        if n < 8:
            res = 0.0
            for k in range(lo, lo + n):
                res += a[k]
            return res
        r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
        r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
        i = 8
        whole = n - n % 8
        while i < whole:
            k = lo + i
            r0 += a[k]
            r1 += a[k + 1]
            r2 += a[k + 2]
            r3 += a[k + 3]
            r4 += a[k + 4]
            r5 += a[k + 5]
            r6 += a[k + 6]
            r7 += a[k + 7]
            i += 8
        res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        while i < n:
            res += a[lo + i]
            i += 1
        return res

    @numba.njit(cache=True, nogil=True)
    def pairwise_sum(a, lo, n):  # type: ignore[no-untyped-def]
        """numpy's pairwise sum of ``a[lo:lo + n]`` (``np.add.reduce`` along a contiguous axis).

        Above 128 values numpy sums the two halves (the first a multiple of 8
        long) and adds them; this walks the same tree with an explicit stack
        (numba's cache does not reload recursive functions safely).
        """
        if n <= 128:
            return block_sum(a, lo, n)
        los = np.empty(64, dtype=np.int64)
        ns = np.empty(64, dtype=np.int64)
        right_done = np.zeros(64, dtype=np.bool_)
        lefts = np.empty(64)
        top = 0
        los[0], ns[0], right_done[0] = lo, n, False
        while True:
            # Descend left while the frame is above one block.
            while ns[top] > 128:
                half = ns[top] // 2
                half -= half % 8
                los[top + 1], ns[top + 1], right_done[top + 1] = los[top], half, False
                top += 1
            val = block_sum(a, los[top], ns[top])
            # Return ``val`` up the stack.
            while True:
                if top == 0:
                    return val
                top -= 1
                if not right_done[top]:
                    lefts[top] = val
                    right_done[top] = True
                    half = ns[top] // 2
                    half -= half % 8
                    los[top + 1], ns[top + 1], right_done[top + 1] = los[top] + half, ns[top] - half, False
                    top += 1
                    break
                val = lefts[top] + val


def warm_up(*steps: Callable[[], None]) -> None:
    """Run each of ``steps`` (tiny calls that compile, or load from numba's cache, some loops) when
    the fast path runs: compiling belongs in construction, not in the first timed tick."""
    if compiled():
        for step in steps:
            step()


def resolve(name: str | None) -> str:
    """The implementation a component uses: ``name`` if given (checked), else ``BACKEND``; numpy without numba.

    Raises:
        ValueError: an unknown name.
    """
    chosen = BACKEND if name is None else name
    if chosen not in BACKENDS:
        raise ValueError(f"unknown kernels {chosen!r}; valid: {', '.join(BACKENDS)}")
    return "numpy" if numba is None else chosen

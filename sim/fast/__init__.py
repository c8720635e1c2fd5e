"""The simulator's compiled loops, one module per domain module (the rule of ``planner.fast``).

``sim/fast/X.py`` holds the compiled loops of ``sim/X.py`` and nothing else;
the numba handle, the one ``PEEKPASS_KERNELS`` switch and the pairwise sum
are ``planner.fast.base``'s. Each loop repeats its numpy reference's
floating-point operations in the reference's order, so a crowd stepped with
them is bit-identical to one stepped with numpy
(``tests/sim/test_crowd_kernels.py`` checks positions after hundreds of steps
with ``==``).
"""

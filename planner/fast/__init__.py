"""The planner's compiled loops, one module per domain module.

``planner/fast/X.py`` holds the compiled loops of ``planner/X.py`` and
nothing else; ``planner.fast.base`` holds the numba handle, the one
``PEEKPASS_KERNELS`` switch and the helpers the loops share (the simulator's
``sim.fast`` reuses them). The loops work on arrays only: the numpy
references, and the one call in each domain module that picks the compiled
loop or its reference, stay in ``planner/X.py``.
"""

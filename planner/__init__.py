"""peekpass planner: pure, synchronous planning code (no I/O, no app/sim/drivers imports).

Modules, in pipeline order: ``state`` (typed data crossing stage boundaries),
``mapping`` (costmap, visibility, frontier), ``prediction`` (sampled human futures),
``primitives`` (feasible motion-primitive rollouts), ``risk`` (CVaR and the
hypothetical-human risk Psi), ``peek_pass`` (the paper's planner), ``baselines``.
"""

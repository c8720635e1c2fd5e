"""peekpass planner: pure, synchronous planning code (no I/O, no app/sim/drivers imports).

Modules, in pipeline order: ``state`` (typed data crossing stage boundaries),
``mapping`` (costmap, visibility, frontier), ``prediction`` (sampled human futures),
``primitives`` (feasible motion-primitive rollouts), ``closest_approach`` (pairwise
distance kernels), ``risk`` (CVaR, collision losses and the hypothetical-human risk
Psi), ``critics`` (one module per cost term), ``peek_pass`` (the paper's planner:
search, sum the critics, pick, label), ``baselines``.
"""

"""The ``distilled`` planner: a learned policy picks the first primitive, the risk critics guard it.

- ``planner.distilled.policy``: the policy's features, choices and numpy forward pass;
- ``planner.distilled.guard``: the guard, the chosen subtree scored as ``peek`` scores it;
- ``planner.distilled.planner``: the planner, which falls back on ``peek`` when the guard refuses.
"""

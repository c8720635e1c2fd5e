"""The paper's baselines behind the common planner interface: CADRL, PSMM and HATEB.

CADRL: Chen et al. 2017 (value network, one-step lookahead). PSMM: Truong & Ngo
2017 (proactive social motion model). HATEB: Singamaneni et al. 2021 (CoHAN's
human-aware timed elastic band). Each module is imported on demand through
``planner.registry``.
"""

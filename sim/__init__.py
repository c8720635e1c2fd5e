"""peekpass's built-in 2D hallway crowd simulator (a real backend, not a test double).

The hallway trials of Sharma & How, "Look Before You Leap: Socially Acceptable
High-Speed Ground Robot Navigation in Crowded Hallways", in modules read in
data-flow order:

- ``world``: the hallway, its walls and boxes, the 0.05 m occupancy grid;
- ``crowd``: the social-force humans (Helbing & Molnár 1995);
- ``robot``: the unicycle and its profiles (``default`` 3 m/s, ``hardware`` 1 m/s);
- ``sensors``: lidar and depth-camera ray casting, visibility grid;
- ``scene``: the frozen types a scenario is made of (``Scenario``, ``HumanSpec``);
- ``scenarios`` and ``populate``: named scenarios and the seeded crowd they draw;
- ``metrics``: per-episode social-navigation measures (docs/METRICS.md);
- ``backend``: ``SimBackend``, all of the above behind ``backend.RobotBackend``.

Its consumers live outside it: headless episodes (``peekpass run``), sweeps and
the HighwayEnv adapter in ``experiments``, benchmarks in ``bench``.

Modules are imported on demand (``import sim.backend``); this package imports nothing.
"""

"""Every benchmark behind ``peekpass bench TARGET`` (one module each, ``run(args) -> int``).

Wall-clock figures of the planner (``planner``, ``planner_scaling``,
``planner_heldout``), the simulator (``sim``, ``crowd_models``), the predictor,
the tracker and the sweep engines, measured headless; and of the web app itself
(``stream``: frame encoding, ``load``, ``load_recording`` and ``busy``: the whole
server under load, ``tuning``: the loop beside a tuning job) and the CAN drive
under the safety governor (``can``). ``dispatch`` routes each target;
``scenes`` is the planner's benchmark scene and ``child`` the server to measure
(``peekpass serve`` in a child process, or the app in a thread), shared by the
benchmarks and the tests.

It sits above the app's web face and runtime (it measures them) and below the
command line, which only routes to it (``app.cli`` -> ``bench.dispatch``).
"""

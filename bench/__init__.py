"""Benchmarks behind ``peekpass bench planner|sim|predictor|sweep`` (one module each, ``run(args) -> int``).

Wall-clock figures of the planner, the simulator, the predictor and the sweep engines, measured
headless; ``app.bench.dispatch`` routes each target here or, for the web
app's own benchmarks (``stream``, ``load``, ``can``), to ``app.bench``. This
package never imports ``app``.
"""

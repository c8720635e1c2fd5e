"""``peekpass sweep --figure NAME``: run a figure's episodes, then write CSV, PNG and summary.

Outputs under ``--out`` (default ``results/``): ``episodes/<hash>.json`` (one
per episode, reused on re-runs and across figures), ``<figure>.csv`` (one row
per episode with its seed and full config), ``<figure>.png`` and
``<figure>.md``. With ``--env highway`` the files are named
``<figure>-highway.*``. Planners or scenarios that are not built yet are
skipped and named, never replaced by other numbers.

Reference: A. Sharma and J. P. How, "Look Before You Leap: Socially Acceptable
High-Speed Ground Robot Navigation in Crowded Hallways".
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import importlib
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from pydantic import ValidationError

from experiments.episode import perception_from_args
from experiments.errors import UsageError
from experiments.highway import require_highway
from experiments.sweeps import perception_figure, plots, summary
from experiments.sweeps.config import ConfigError, EpisodeConfig, predictor_arms, rear_model_arms
from experiments.sweeps.figures import FIGURES, VARY_CHOICES, Figure, SweepOptions
from experiments.sweeps.runner import SweepReport, run_sweep
from experiments.sweeps.stats import Row
from perception import perception_spec
from planner.config import PlannerParams
from planner.prediction.factory import PREDICTORS
from planner.prediction.rear_yield import REAR_MODELS
from planner.registry import available_planners, make_planner, uses_predictor


@dataclass
class SweepOutput:
    """Where a sweep wrote its files, and what it skipped."""

    csv: Path
    png: Path
    markdown: Path
    report: SweepReport
    notes: list[str] = field(default_factory=list)


#: Plot of each figure but ``laned``, whose title names its environment.
PLOTTERS: dict[str, Callable[[Sequence[Row], Path], None]] = {
    "length": plots.plot_length,
    "social": plots.plot_social,
    "speed": plots.plot_speed,
    "demos": plots.plot_demos,
    "occlusion": plots.plot_occlusion,
    "rear": plots.plot_rear,
    "emergence": plots.plot_emergence,
    "perception": perception_figure.plot,
}


def _peek_weights() -> tuple[float, float]:
    """The peek planner's default c1 and c3 (R1 scales both)."""
    planner = make_planner("peek")
    for attr in ("params", "config", "parameters"):
        params = getattr(planner, attr, None)
        if params is not None and hasattr(params, "c1") and hasattr(params, "c3"):
            return float(params.c1), float(params.c3)
    raise UsageError("the peek planner does not expose its weights c1, c3 (planner.params)")


def _available(env: str) -> tuple[set[str], set[str] | None]:
    """Planners that can be built, and scenario names (None: any name, checked by the env)."""
    planners = set(available_planners())
    if env == "highway":
        try:
            require_highway()
        except ImportError as exc:
            raise UsageError(str(exc)) from None
        return planners, None
    try:
        scenarios = importlib.import_module("sim.scenarios")
        importlib.import_module("experiments.episode")
    except ModuleNotFoundError as exc:
        raise UsageError(f"the simulator is not available yet ({exc.name} missing)") from None
    return planners, set(scenarios.SCENARIOS)


def _filter(configs: list[EpisodeConfig], planners: set[str], scenarios: set[str] | None) -> tuple[
    list[EpisodeConfig], list[str]
]:
    notes = []
    missing_p = sorted({c.planner for c in configs} - planners)
    if missing_p:
        notes.append(f"Skipped planners not available yet: {', '.join(missing_p)} (no rows for them).")
    missing_s = sorted({c.scenario for c in configs} - scenarios) if scenarios is not None else []
    if missing_s:
        notes.append(f"Skipped scenarios not available yet: {', '.join(missing_s)} (no rows for them).")
    kept = [c for c in configs if c.planner in planners and (scenarios is None or c.scenario in scenarios)]
    return kept, notes


def write_csv(rows: Sequence[Row], path: Path) -> None:
    """One row per episode; columns are the union of all rows' keys, config first."""
    columns: dict[str, None] = {}
    for row in rows:
        columns.update(dict.fromkeys(row))
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(columns), restval="")
        writer.writeheader()
        writer.writerows(rows)


def sweep(
    figure_name: str,
    opts: SweepOptions,
    out_dir: Path,
    *,
    workers: int = 1,
    cluster: str | None = None,
    progress: bool = True,
) -> SweepOutput:
    """Run one figure and write its CSV, PNG and markdown summary.

    Raises:
        UsageError: unknown figure, an env the figure cannot use, or the
            simulator / a required planner is missing.
    """
    figure: Figure | None = FIGURES.get(figure_name)
    if figure is None:
        raise UsageError(f"unknown figure {figure_name!r}; valid figures: {', '.join(FIGURES)}")
    if opts.env not in figure.envs:
        raise UsageError(f"figure {figure_name!r} runs only in: {', '.join(figure.envs)}")
    if opts.first_seed is not None and opts.first_seed < 0:
        raise UsageError(f"--first-seed must be >= 0, got {opts.first_seed}")
    if opts.seeds is not None and opts.seeds < 1:
        raise UsageError(f"--seeds must be >= 1, got {opts.seeds}")
    if opts.max_time_s is not None and not opts.max_time_s > 0:
        raise UsageError(f"--max-time must be > 0, got {opts.max_time_s}")
    if workers < 1:
        raise UsageError(f"--workers must be >= 1, got {workers}")
    if opts.vary not in VARY_CHOICES:
        raise UsageError(f"--vary must be one of {', '.join(VARY_CHOICES)}, got {opts.vary!r}")
    if opts.vary != "both" and figure_name != "laned":
        raise UsageError(f"--vary applies to figure 'laned' only, not {figure_name!r}")
    if opts.miss_rates is not None:
        if figure_name != "perception":
            raise UsageError(f"--miss-rates applies to figure 'perception' only, not {figure_name!r}")
        if any(m > 1.0 for m in opts.miss_rates):
            raise UsageError(f"--miss-rates must be in [0, 1], got {','.join(f'{m:g}' for m in opts.miss_rates)}")
    planners, scenarios = _available(opts.env)
    if figure_name == "laned":
        if "peek" not in planners:
            raise UsageError("figure 'laned' needs the peek planner, which is not available yet")
        c1, c3 = _peek_weights()
        opts = dataclasses.replace(opts, c1=c1, c3=c3)
    configs, notes = _filter(figure.build(opts), planners, scenarios)
    if opts.planners is not None:
        unknown = sorted(set(opts.planners) - {c.planner for c in configs})
        if unknown:
            raise UsageError(f"--planners: {', '.join(unknown)} not among figure {figure_name!r}'s planners "
                             f"({', '.join(sorted({c.planner for c in configs}))})")
        configs = [c for c in configs if c.planner in opts.planners]
        notes.append(f"Reduced grid: planners {', '.join(opts.planners)} only.")
    if opts.predictors is not None and figure_name != "rear":  # the rear figure builds its own arms
        configs = _with_predictor_arms(configs, opts.predictors)
        notes.append(f"Predictor arms: {', '.join(opts.predictors)} (rows of planner+predictor; "
                     "the default predictor's arm keeps the plain planner name).")
    if opts.rear_models is not None and figure_name != "rear":
        configs = _with_rear_model_arms(configs, opts.rear_models)
        notes.append(f"Rear-model arms: {', '.join(opts.rear_models)} (rows of planner[+predictor]+rear-<model>).")
    if opts.perception is not None and figure_name != "perception":
        if opts.env != "peekpass":
            raise UsageError("--perception tracker runs in the peekpass simulator only")
        configs = [dataclasses.replace(c, perception=opts.perception) for c in configs]
        notes.append(f"Perception: the lidar tracker ({opts.perception}) instead of truth, in every episode.")
    if opts.planner_overrides:
        configs = with_planner_overrides(configs, opts.planner_overrides, figure_name)
        notes.append("Planner overrides in every peek-family episode (the baselines take none): "
                     + ", ".join(f"{name}={value:g}" for name, value in opts.planner_overrides) + ".")
    stack = "raw" if opts.raw or opts.env == "highway" else "shipped"
    configs = [dataclasses.replace(c, stack=stack) for c in configs]
    if opts.crowd_model is not None and opts.crowd_model != "social-force":
        if opts.env != "peekpass":
            raise UsageError("--crowd-model runs in the peekpass simulator only")
        configs = [dataclasses.replace(c, crowd_model=opts.crowd_model) for c in configs]
        notes.append(f"Crowd model: {opts.crowd_model} instead of the built-in social force, in every episode.")
    if opts.walker_speed_limit_mps is not None:
        if opts.env != "peekpass":
            raise UsageError("--walker-speed-limit runs in the peekpass simulator only")
        configs = [dataclasses.replace(c, walker_speed_limit_mps=opts.walker_speed_limit_mps) for c in configs]
        notes.append(f"Walker speed limit: every simulated person at most {opts.walker_speed_limit_mps:g} m/s, "
                     "in every episode.")
    if opts.hidden_speed_bound_mps is not None:
        if opts.env != "peekpass":
            raise UsageError("--hidden-speed-bound runs in the peekpass simulator only")
        configs = [dataclasses.replace(c, hidden_speed_bound_mps=opts.hidden_speed_bound_mps) for c in configs]
        notes.append(f"Hidden-speed bound: the fail-safe of planner and governor assumes hidden people at most "
                     f"{opts.hidden_speed_bound_mps:g} m/s (default 1.5), in every episode.")
    if opts.quick:
        notes.append("Quick version: fewer speeds and seeds and a shorter hallway/time limit than the paper's.")
    if opts.miss_rates is not None:
        notes.append(f"Reduced grid: tracker arms at missed-detection rates {', '.join(f'{m:g}' for m in opts.miss_rates)} "
                     "only (and truth).")
    if opts.holds is not None:
        if figure_name != "emergence":
            raise UsageError(f"hold distances apply to figure 'emergence' only, not {figure_name!r}")
        notes.append(f"Reduced grid: hold distances {', '.join(f'{h:g}' for h in opts.holds)} m.")
    if opts.speeds is not None or opts.scenarios is not None or opts.max_time_s is not None:
        notes.append(f"Reduced grid: speeds={opts.speeds or 'figure default'}, scenarios="
                     f"{opts.scenarios or 'figure default'}, max_time_s={opts.max_time_s or 'scenario default'}.")
    stem = figure_name if opts.env == "peekpass" else f"{figure_name}-{opts.env}"
    if stack == "raw" and opts.env == "peekpass":
        stem += "-raw"
    if opts.crowd_model is not None and opts.crowd_model != "social-force":
        stem += f"-{opts.crowd_model}"
    if opts.walker_speed_limit_mps is not None:
        stem += f"-limit{opts.walker_speed_limit_mps:g}"
    if opts.hidden_speed_bound_mps is not None:
        stem += f"-bound{opts.hidden_speed_bound_mps:g}"
    for name, value in opts.planner_overrides:
        stem += f"-{name}{value:g}"
    if opts.vary != "both":
        stem += f"-vary-{opts.vary}"
        notes.append(f"R1 moves the ratio 1/(c1 c3) with {opts.vary} alone (the other weight at its default).")
    report = run_sweep(configs, out_dir, workers=workers, cluster=cluster, desc=stem, progress=progress)
    rows = [o.row() for o in report.outcomes]
    out = SweepOutput(out_dir / f"{stem}.csv", out_dir / f"{stem}.png", out_dir / f"{stem}.md", report, notes)
    write_csv(rows, out.csv)
    ok_rows = [r for r in rows if not r.get("error")]
    if figure_name == "laned":
        where = "highway-env" if opts.env == "highway" else "peekpass simulator"
        plots.plot_laned(ok_rows, out.png, f"average speed vs exploration (R1, {where})")
    else:
        PLOTTERS[figure_name](ok_rows, out.png)
    out.markdown.write_text(summary.render(figure, rows, out.png.name, notes))
    return out


def with_planner_overrides(
    configs: Sequence[EpisodeConfig], overrides: Sequence[tuple[str, float]], figure_name: str = ""
) -> list[EpisodeConfig]:
    """``configs`` with ``overrides`` added to every peek-family planner's parameters.

    The overrides enter each episode's key, so they never reuse an episode run
    without them; the baselines (other parameter sets) are left as they are.

    Raises:
        UsageError: a name the figure already sets per cell (e.g. R1's ``c1``, ``c3``).
    """
    out = []
    for config in configs:
        if not uses_predictor(config.planner):
            out.append(config)
            continue
        params = config.params
        clash = sorted(name for name, _ in overrides if name in params)
        if clash:
            raise UsageError(f"--set {', '.join(clash)}: figure {figure_name!r} sets it in its own cells")
        params.update(overrides)
        out.append(dataclasses.replace(config, planner_params=tuple(sorted(params.items()))))
    return out


#: Planner parameters ``--set`` refuses, with the flag that sets them for planner and stack alike.
_SET_BY_FLAGS = {
    "seed": "each episode's planner samples with the episode's seed (--first-seed, --seeds)",
    "failsafe": "the fail-safe is on in the shipped stack and off with --raw",
    "hidden_speed_bound_mps": "use --hidden-speed-bound (it sets the planner's and the governor's bound alike)",
}


def planner_overrides(texts: Sequence[str] | None) -> tuple[tuple[str, float], ...]:
    """Parse ``--set NAME=VALUE`` options into sorted ``PlannerParams`` overrides.

    Raises:
        UsageError: not NAME=VALUE, an unknown or non-numeric parameter, a value its
            field refuses, or a name given twice.
    """
    fields = PlannerParams.model_fields
    numeric = sorted(n for n, f in fields.items() if f.annotation in (float, int) and n not in _SET_BY_FLAGS)
    values: dict[str, float] = {}
    for text in texts or ():
        name, sep, raw = text.partition("=")
        name = name.strip()
        if not sep or not name:
            raise UsageError(f"--set takes NAME=VALUE, got {text!r}")
        if name in _SET_BY_FLAGS:
            raise UsageError(f"--set {name}: {_SET_BY_FLAGS[name]}")
        if name not in numeric:
            raise UsageError(f"--set: {name!r} is not a numeric planner parameter; valid: {', '.join(numeric)}")
        if name in values:
            raise UsageError(f"--set: {name} given twice")
        try:
            value = float(raw)
        except ValueError:
            raise UsageError(f"--set {name}: {raw.strip()!r} is not a number") from None
        try:
            PlannerParams.model_validate({name: value})
        except ValidationError as exc:
            raise UsageError(f"--set {name}={value:g}: {exc.errors()[0]['msg']}") from None
        values[name] = value
    return tuple(sorted(values.items()))


def _with_predictor_arms(configs: list[EpisodeConfig], predictors: Sequence[str]) -> list[EpisodeConfig]:
    unknown = [p for p in predictors if p not in PREDICTORS]
    if unknown:
        raise UsageError(f"unknown predictor(s) {', '.join(unknown)}; valid predictors: {', '.join(PREDICTORS)}")
    try:
        return predictor_arms(configs, predictors, PlannerParams().predictor, uses_predictor)
    except ConfigError as exc:
        raise UsageError(f"--predictors: {exc}") from None


def _with_rear_model_arms(configs: list[EpisodeConfig], rear_models: Sequence[str]) -> list[EpisodeConfig]:
    unknown = [m for m in rear_models if m not in REAR_MODELS]
    if unknown:
        raise UsageError(f"unknown rear model(s) {', '.join(unknown)}; valid rear models: {', '.join(REAR_MODELS)}")
    try:
        return rear_model_arms(configs, rear_models, uses_predictor)
    except ConfigError as exc:
        raise UsageError(f"--rear-models: {exc}") from None


def _floats(text: str | None, flag: str = "--speeds") -> tuple[float, ...] | None:
    if text is None:
        return None
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise UsageError(f"{flag} must be comma-separated numbers, got {text!r}") from None
    if not values or any(not (v >= 0.0) for v in values):
        raise UsageError(f"{flag} must be numbers >= 0, got {text!r}")
    return values


def _names(text: str | None, flag: str = "--scenarios") -> tuple[str, ...] | None:
    if text is None:
        return None
    names = tuple(v.strip() for v in text.split(",") if v.strip())
    if not names:
        raise UsageError(f"{flag} needs at least one name")
    return names


def _perception(args: argparse.Namespace) -> str | None:
    """``--perception`` and its fault options as a ``perception_spec`` text (None: truth)."""
    try:
        config = perception_from_args(args)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    return None if config is None else perception_spec(config.faults)


def cli_sweep(args: argparse.Namespace,
              after: Callable[[SweepReport, Path], None] | None = None) -> int:
    """Handler of ``peekpass sweep``; returns 0 when every episode ran, 1 otherwise.

    ``after`` is called with the report and the output folder once the outputs
    are written (the app's ``--record`` re-runs chosen episodes through it).
    """
    opts = SweepOptions(
        quick=bool(args.quick),
        seeds=args.seeds,
        env=getattr(args, "env", "peekpass"),
        speeds=_floats(getattr(args, "speeds", None)),
        scenarios=_names(getattr(args, "scenarios", None)),
        max_time_s=getattr(args, "max_time", None),
        vary=getattr(args, "vary", "both"),
        first_seed=getattr(args, "first_seed", None),
        predictors=_names(getattr(args, "predictors", None) or getattr(args, "predictor", None), "--predictors"),
        rear_models=_names(getattr(args, "rear_models", None) or getattr(args, "rear_model", None), "--rear-models"),
        holds=_floats(getattr(args, "holds", None), "--holds"),
        perception=_perception(args),
        raw=bool(getattr(args, "raw", False)),
        miss_rates=_floats(getattr(args, "miss_rates", None), "--miss-rates"),
        crowd_model=getattr(args, "crowd_model", None),
        walker_speed_limit_mps=getattr(args, "walker_speed_limit", None),
        hidden_speed_bound_mps=getattr(args, "hidden_speed_bound", None),
        planners=_names(getattr(args, "planners", None), "--planners"),
        planner_overrides=planner_overrides(getattr(args, "set", None)),
    )
    out = sweep(args.figure, opts, Path(args.out), workers=args.workers or 1, cluster=args.cluster)
    for note in out.notes:
        print(note, file=sys.stderr)
    report = out.report
    print(f"{args.figure}: {len(report.outcomes)} episodes ({report.reused} reused, {report.ran} run, "
          f"{len(report.failed)} failed)")
    for path in (out.csv, out.png, out.markdown):
        print(f"wrote {path}")
    if after is not None:
        after(report, Path(args.out))
    if not report.outcomes:
        print("nothing ran: no planner or scenario of this figure is available yet", file=sys.stderr)
        return 1
    return 1 if report.failed else 0


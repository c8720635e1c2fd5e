"""The ``peekpass`` command line.

Each subcommand's handler lives in the module that owns the feature (the
handlers of ``run``, ``sweep`` and ``replan``, which wrap the headless runners
and the recording library, live here in ``app.cli``) and is imported only when
that subcommand runs, so ``peekpass run`` never pays for
torch or FastAPI imports it does not need. Handlers take the parsed arguments
and return an exit code; a ``UsageError`` becomes exit code 2 with its message.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Callable, Sequence

from bench.dispatch import BENCHMARKS
from experiments.errors import UsageError
from planner.prediction.factory import PREDICTORS
from planner.prediction.rear_yield import REAR_MODELS

__all__ = ["HANDLERS", "UsageError", "build_parser", "main"]

Handler = Callable[[argparse.Namespace], int]

#: subcommand -> "module:function"
HANDLERS: dict[str, str] = {
    "serve": "app.web.server:cli_serve",
    "run": "app.cli.run:cli_run",
    "replay": "app.web.replay:cli_replay",
    "replan": "app.cli.replan:cli_replan",
    "sweep": "app.cli.sweep:cli_sweep",
    "bench": "bench.dispatch:cli_bench",
    "train-predictor": "training.predictor:cli_train",
    "eval-predictor": "training.predictor:cli_eval",
    "train-baseline": "training.baseline:cli_train",
    "train-distilled": "training.distilled:cli_train",
    "eval-distilled": "training.distilled_eval:cli_eval",
    "golden": "experiments.golden:cli_golden",
    "socnav": "experiments.socnav:cli_socnav",
    "tune": "experiments.tuning.cli:cli_tune",
    "export-rosbag": "app.ros.export:cli_export",
    "replan-rosbag": "app.ros.replan:cli_replan",
    "ros-check": "app.ros.check:cli_check",
}


def _non_negative(text: str) -> float:
    value = float(text)
    if not value >= 0.0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


def _perception_options(sub: argparse.ArgumentParser) -> None:
    """``--perception truth|tracker`` and the tracker path's fault parameters (run and sweep)."""
    sub.add_argument("--perception", choices=["truth", "tracker"], default=None,
                     help="the planner's people: the simulator's visible humans (truth, default) or the lidar tracker")
    sub.add_argument("--miss-rate", type=_non_negative, default=None, help="tracker: missed detections, 0-1 (default 0.1)")
    sub.add_argument("--false-positives", type=_non_negative, default=None,
                     help="tracker: false detections per scan (default 0.05)")
    sub.add_argument("--position-noise", type=_non_negative, default=None,
                     help="tracker: detection position noise [m] (default 0.05)")
    sub.add_argument("--latency", type=_non_negative, default=None, help="tracker: detection latency [s] (default 0.1)")


def _crowd_model_option(sub: argparse.ArgumentParser) -> None:
    """``--crowd-model social-force|jupedsim`` (run, sweep and serve)."""
    sub.add_argument("--crowd-model", choices=["social-force", "jupedsim"], default=None,
                     help="who moves the simulated people: the built-in social force (default) or JuPedSim's "
                     "collision-free speed model (the 'jupedsim' extra; docs/SOCNAV.md)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="peekpass",
        description="Risk-aware peek-and-pass navigation for fast ground robots in crowded hallways: "
        "the dashboard server, headless episodes, sweeps, benchmarks and training.",
        epilog="Each command has its own --help. The README (README.md in the project) explains "
        "every command, its settings and the PEEKPASS_* environment variables.",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    serve = sub.add_parser("serve", help="start the dashboard server")
    serve.add_argument("--backend", choices=["sim", "can", "ros"], default=None)
    serve.add_argument("--rosbridge", default=None, metavar="URL",
                       help="ros backend: the robot's rosbridge, ws://HOST:9090 (PEEKPASS_ROS_ROSBRIDGE)")
    serve.add_argument("--distro", choices=["humble", "jazzy"], default=None,
                       help="ros backend: the robot's ROS 2 distribution (PEEKPASS_ROS_DISTRO)")
    serve.add_argument("--people", choices=["tracker", "none"], default=None,
                       help="ros backend without a tracks topic: people from the lidar tracker (default) "
                       "or none (PEEKPASS_ROS_PEOPLE)")
    serve.add_argument("--host", default=None)
    serve.add_argument("--port", type=int, default=None)
    serve.add_argument("--scenario", default=None)
    serve.add_argument("--planner", default=None)
    serve.add_argument("--predictor", choices=PREDICTORS, default=None,
                       help="human predictor at start (PEEKPASS_PREDICTOR; default: the planner's, cv)")
    serve.add_argument("--rear-model", choices=REAR_MODELS, default=None,
                       help="rear model of the prediction at start (PEEKPASS_REAR_MODEL; default: the planner's, none)")
    _crowd_model_option(serve)
    serve.add_argument("--no-demo", action="store_true", help="do not start the demo mission")
    serve.add_argument("--fake-odrive", action="store_true", help="simulated ODrive nodes on a virtual CAN bus")
    serve.add_argument("--viser-port", type=int, default=None)
    serve.add_argument("--estop-port", type=int, default=None,
                       help="port of the reserved e-stop listener (PEEKPASS_ESTOP_PORT)")
    serve.add_argument("--foxglove-port", type=int, default=None,
                       help="publish the recorded channels live to Foxglove on 127.0.0.1 (PEEKPASS_FOXGLOVE_PORT)")

    run = sub.add_parser("run", help="run one headless episode and print its metrics")
    run.add_argument("--scenario", required=True)
    run.add_argument("--planner", default="peek", help="planner name (default peek)")
    run.add_argument("--seed", type=int, default=0)
    run.add_argument("--human-speed", type=float, default=None, help="walker speed [m/s]")
    run.add_argument("--width", type=float, default=None, help="hallway width [m]")
    run.add_argument("--density", type=float, default=None, help="humans per 10 m of hallway")
    run.add_argument("--max-time", type=float, default=None, help="episode time limit [s]")
    run.add_argument("--json", action="store_true", help="print one JSON object")
    run.add_argument("--predictor", choices=PREDICTORS, default=None,
                     help="human predictor of the peek planners (default: the planner's, cv)")
    run.add_argument("--rear-model", choices=REAR_MODELS, default=None,
                     help="how the peek planners predict humans closing in from behind (default: the planner's, none)")
    run.add_argument("--rear-walkers", default=None,
                     help="simulated walkers behind a slower body: legacy (default), yield, blind (never yield)")
    run.add_argument("--record", default=None, metavar="FILE", help="record every tick to this MCAP file")
    run.add_argument("--rosbag", default=None, metavar="OUT_DIR",
                     help="also write the run as a ROS 2 bag (rosbag2, MCAP) in this new folder")
    _perception_options(run)
    _crowd_model_option(run)
    run.add_argument("--raw", action="store_true", help="the planner alone: no governor and the planner's failsafe=0 (default: the shipped stack, planner + governor as serve runs them)")

    replay = sub.add_parser("replay", help="serve the dashboard replaying an MCAP recording")
    replay.add_argument("file")
    replay.add_argument("--host", default="127.0.0.1")
    replay.add_argument("--port", type=int, default=8000)
    replay.add_argument("--check", action="store_true",
                        help="read the file, print its ticks and what was skipped as damaged, and exit")

    replan = sub.add_parser("replan", help="re-plan a recording open loop and diff it per tick")
    replan.add_argument("file")
    replan.add_argument("--planner", required=True)
    replan.add_argument("--json", action="store_true", help="print one JSON object")
    replan.add_argument("--tolerance", type=float, default=1e-6, help="cost difference that counts [-]")

    sweep = sub.add_parser("sweep", help="run an experiment sweep (CSV, PNG, summary)")
    sweep.add_argument("--figure", required=True)
    sweep.add_argument("--seeds", type=int, default=None)
    sweep.add_argument(
        "--first-seed", type=int, default=None,
        help="first seed of every cell (default 1000, the evaluation range; below 1000 to tune)",
    )
    sweep.add_argument("--workers", type=int, default=None)
    sweep.add_argument("--quick", action="store_true")
    sweep.add_argument("--out", default="results")
    sweep.add_argument("--record", choices=["failures", "all"], default=None,
                       help="re-run the failed (or all) episodes recorded to OUT/recordings/*.mcap")
    sweep.add_argument("--cluster", default=None, help="Dask scheduler address")
    sweep.add_argument("--env", choices=["peekpass", "highway"], default="peekpass")
    sweep.add_argument("--speeds", default=None, help="comma-separated walker speeds [m/s] (overrides the grid)")
    sweep.add_argument("--scenarios", default=None, help="comma-separated scenarios (overrides the figure's)")
    sweep.add_argument("--max-time", type=float, default=None, help="episode time limit [s]")
    sweep.add_argument("--holds", default=None, metavar="M,M,..",
                       help="emergence: hold distances [m] replacing the figure's grid")
    sweep.add_argument("--planners", default=None, metavar="A,B,..",
                       help="comma-separated planners: only these of the figure's")
    sweep.add_argument("--walker-speed-limit", type=float, default=None, metavar="MPS",
                       help="every simulated person's speed at most MPS in every episode (e.g. the "
                            "hidden-speed bound, 1.5: R6's scenes with walkers the fail-safe covers)")
    sweep.add_argument("--hidden-speed-bound", type=float, default=None, metavar="MPS",
                       help="the fail-safe's top speed of a hidden person, for planner and governor alike, "
                            "in every episode (default 1.5; a sweep of the bound runs one per value)")
    sweep.add_argument("--set", action="append", default=None, metavar="NAME=VALUE",
                       help="a planner parameter (PlannerParams) in every peek-family episode, e.g. "
                            "c_failsafe_speed=50; repeatable; part of each episode's key and the files' names")
    sweep.add_argument("--miss-rates", default=None, metavar="R,R,..",
                       help="perception: the tracker arms' missed-detection rates (default 0,0.1,0.2,0.3,0.4; truth always runs)")
    _perception_options(sweep)
    _crowd_model_option(sweep)
    arms = sweep.add_mutually_exclusive_group()
    arms.add_argument("--predictors", default=None,
                      help=f"comma-separated predictors run as arms of the peek planners ({', '.join(PREDICTORS)})")
    arms.add_argument("--predictor", choices=PREDICTORS, default=None,
                      help="one predictor for every peek planner (same as --predictors NAME)")
    rear_arms = sweep.add_mutually_exclusive_group()
    rear_arms.add_argument("--rear-models", default=None,
                           help=f"comma-separated rear models run as arms of the peek planners ({', '.join(REAR_MODELS)})")
    rear_arms.add_argument("--rear-model", choices=REAR_MODELS, default=None,
                           help="one rear model for every peek planner (same as --rear-models NAME)")
    sweep.add_argument(
        "--vary",
        choices=["both", "c1", "c3"],
        default="both",
        help="laned (R1): which weights move the ratio 1/(c1 c3) (both: each by the square root)",
    )
    sweep.add_argument("--raw", action="store_true", help="the planner alone: no governor and the planner's failsafe=0 (default: the shipped stack, planner + governor as serve runs them)")

    bench = sub.add_parser("bench", help="benchmarks")
    bench.add_argument("target", choices=list(BENCHMARKS))
    bench.add_argument("--json", action="store_true")
    bench.add_argument("--humans", type=int, default=None)
    bench.add_argument("--planner", default=None)
    bench.add_argument("--predictor", choices=PREDICTORS, default=None, help="planner bench: the human predictor")
    bench.add_argument("--repeats", type=int, default=None)
    bench.add_argument("--scaling", action="store_true",
                       help="planner: tick time against candidates, humans and Psi samples (bench.planner_scaling); "
                       "sim: crowd step time from 10 to 1000 humans at constant density (CSV + PNG)")
    bench.add_argument("--plot", default=None, help="planner --scaling: write the figure (PNG) here")
    bench.add_argument("--heldout-seeds", type=int, default=None,
                       help="planner --planner distilled: held-out seeds (from 1000) per scenario of the held-out section")
    bench.add_argument("--heldout-time", type=float, default=None,
                       help="planner --planner distilled: simulated seconds recorded per held-out episode")
    bench.add_argument("--duration", type=float, default=None, help="seconds")
    bench.add_argument("--busy", type=int, default=None,
                       help="load: serve at 20 Hz beside this many busy processes (pure-Python spin loops) and "
                       "report deadline misses, holds, tick p95 and stream rate (default --duration 180)")
    bench.add_argument("--recording", choices=["on", "off", "compare"], default=None,
                       help="load: mission recording on (the server's default), off, or both in one run")
    bench.add_argument("--out", default=None, help="sim --scaling: folder for crowd-scaling.csv/png (default docs/figures)")
    bench.add_argument("--episodes", type=int, default=None,
                       help="sweep: a fixed random subset of this many episodes of the R2 grid")
    bench.add_argument("--quick", action="store_true", help="sweep: the length figure's quick grid")
    bench.add_argument("--engines", default=None,
                       help="sweep: comma-separated KIND:WORKERS, KIND pool or dask (default pool:2,dask:1,dask:2)")
    bench.add_argument("--max-time", type=float, default=None, help="sweep: cap every episode's simulated time [s]")
    bench.add_argument("--first-seed", type=int, default=None, help="tracker: first seed (default 1000; < 1000 to tune)")

    train = sub.add_parser("train-predictor", help="train a learned predictor (Social GAN or resmix)")
    train.add_argument("--model", choices=["sgan", "resmix"], default="sgan")
    train.add_argument("--data", required=True)
    train.add_argument("--leave-out", default=None)
    train.add_argument("--epochs", type=int, default=None, help="epochs (resmix: the most, early stopping decides)")
    train.add_argument("--seed", type=int, default=0)
    train.add_argument("--out", default=None)
    train.add_argument("--device", default=None)

    ev = sub.add_parser("eval-predictor", help="evaluate a predictor (minADE/minFDE)")
    ev.add_argument("--data", required=True)
    ev.add_argument("--predictor", choices=PREDICTORS, default="sgan")
    ev.add_argument("--samples", type=int, default=20)
    ev.add_argument("--weights", default=None)
    ev.add_argument("--json", action="store_true")

    tb = sub.add_parser("train-baseline", help="train a learned baseline")
    tb.add_argument("name", choices=["cadrl"])
    tb.add_argument("--seed", type=int, default=0)
    tb.add_argument("--episodes", type=int, default=None)
    tb.add_argument("--out", default=None)

    td = sub.add_parser("train-distilled", help="train the distilled planner's policy by DAgger on the peek planner")
    td.add_argument("--iterations", type=int, default=None, help="DAgger iterations (default 6)")
    td.add_argument("--episodes", type=int, default=None, help="episodes per iteration (default 40)")
    td.add_argument("--epochs", type=int, default=None, help="training epochs after each iteration (default 12)")
    td.add_argument("--episode-time", type=float, default=None, help="simulated seconds per episode (default 25)")
    td.add_argument("--seed", type=int, default=0)
    td.add_argument("--out", default=None, help="weights .npz (default planner/weights/distilled.npz)")
    td.add_argument("--plot", default=None, help="write the accuracy-per-iteration figure here")
    td.add_argument("--quiet", action="store_true", help="no progress bar")
    td.add_argument("--calibrate-caps", type=int, default=None, metavar="EPISODES",
                    help="keep the network in --out, set its guard caps anew from this many expert episodes")

    ed = sub.add_parser("eval-distilled", help="distilled vs peek on evaluation seeds: agreement, paired metrics")
    ed.add_argument("--seeds", type=int, default=2, help="seeds per cell, from --first-seed (default 2)")
    ed.add_argument("--first-seed", type=int, default=1000,
                    help="first seed (default 1000, held out; below 1000 for tuning the deferral rule)")
    ed.add_argument("--no-defer", action="store_true",
                    help="the guard alone: the policy also drives the ticks DEFER_LABELS would defer, where the caps allow")
    ed.add_argument("--defer", default=None, metavar="LABELS",
                    help="comma-separated labels deferred to peek instead of the shipped set (tuning the rule)")
    ed.add_argument("--json", action="store_true")
    ed.add_argument("--out", default=None, help="write the full report (with per-episode rows) as JSON here")

    tune = sub.add_parser("tune", help="sweep planner parameters and print the speed-safety Pareto front")
    tune.add_argument("--scenario", default=None, help="scenario name (required unless --resume)")
    tune.add_argument("--planner", default="peek")
    tune.add_argument("--range", dest="ranges", action="append", default=[], metavar="NAME=LO:HI:N",
                      help="a planner parameter's values (repeatable), e.g. alpha_peek=0.05:0.5:6")
    tune.add_argument("--seeds", type=int, default=1, help="seeds 0..N-1 (below 1000, the tuning range)")
    tune.add_argument("--speeds", default=None, help="comma-separated walker speeds [m/s]")
    tune.add_argument("--max-time", type=float, default=None, help="episode time limit [s]")
    tune.add_argument("--progress-measure", default="time_to_goal_s", help="time_to_goal_s or avg_speed")
    tune.add_argument("--safety", default="late_detections",
                      help="late_detections, hidden_collisions, hidden_ps_entries, blind_overspeed, "
                      "personal_space_violations, min_distance_m or collisions")
    tune.add_argument("--out", default="results", help="folder of tuning.sqlite3")
    tune.add_argument("--workers", type=int, default=1)
    tune.add_argument("--cluster", default=None, help="Dask scheduler address (as for sweep)")
    tune.add_argument("--resume", default=None, metavar="JOB", help="continue an interrupted job")
    tune.add_argument("--json", action="store_true", help="print one JSON object")
    tune.add_argument("--raw", action="store_true", help="the planner alone: no governor and the planner's failsafe=0 (default: the shipped stack, planner + governor as serve runs them)")

    export = sub.add_parser("export-rosbag", help="write a recording as a ROS 2 bag (rosbag2, MCAP storage)")
    export.add_argument("run", metavar="RUN.mcap")
    export.add_argument("out_dir", metavar="OUT_DIR", help="the bag folder to create (must not exist)")
    export.add_argument("--distro", choices=["humble", "jazzy"], default="humble",
                        help="message definitions (default humble; jazzy stamps /cmd_vel)")

    rb = sub.add_parser("replan-rosbag", help="run a planner on a robot's recorded ROS 2 bag (scan + odometry)")
    rb.add_argument("bag_dir", metavar="BAG_DIR")
    rb.add_argument("--planner", required=True)
    rb.add_argument("--scan-topic", default="/scan")
    rb.add_argument("--odom-topic", default="/odom")
    rb.add_argument("--people-topic", default=None, help="person tracks (people_msgs/People or a PoseArray)")
    rb.add_argument("--people", choices=["tracker", "none"], default="tracker",
                    help="without --people-topic: people from the lidar tracker on the scans (default) or none")
    rb.add_argument("--goal", default=None, metavar="X,Y",
                    help="goal in the odometry frame [m] (default: where the bag's odometry ends)")
    rb.add_argument("--tick-hz", type=float, default=10.0, help="planner ticks per second of bag time")
    rb.add_argument("--json", action="store_true", help="one JSON line per tick, then a summary line")
    rb.add_argument("--record", default=None, metavar="OUT.mcap", help="record the ticks for peekpass replay")

    rc = sub.add_parser("ros-check", help="connect to a robot's rosbridge, list its topics with rates, exit")
    rc.add_argument("--rosbridge", default="ws://127.0.0.1:9090", metavar="URL")
    rc.add_argument("--duration", type=_non_negative, default=2.0, help="seconds to count messages")
    rc.add_argument("--scan-topic", default="/scan")
    rc.add_argument("--odom-topic", default="/odom")
    rc.add_argument("--timeout", type=_non_negative, default=5.0, help="seconds to wait for the connection")
    rc.add_argument("--json", action="store_true")

    sn = sub.add_parser("socnav", help="the robot in place of recorded people (ETH/UCY replay, SocNavBench protocol)")
    sn.add_argument("--data", required=True, metavar="FILE[,FILE..]",
                    help="recordings in the four-column 'frame ped x y' format (comma-separated: one scene)")
    sn.add_argument("--episodes", type=int, default=None, help="episodes to run (default: every eligible person)")
    sn.add_argument("--first-episode", type=int, default=0, help="offset into the selection (default 0)")
    sn.add_argument("--planners", default=None, help="comma-separated planners (default peek,blind,nopeek,cadrl,psmm,hateb)")
    sn.add_argument("--min-length-m", type=float, default=6.0,
                    help="shortest start-to-goal distance of a replaced person [m] (default 6)")
    sn.add_argument("--outside-field", choices=("visible", "unseen"), default="visible",
                    help="the plaza outside the recording's annotated field is visible and empty to the robot's "
                         "sensors (visible-plaza/1, default) or unseen space (unseen-field/1; docs/SOCNAV.md)")
    sn.add_argument("--field-margin-m", type=float, default=None,
                    help="unseen only: how far the annotated field reaches beyond the hull of the annotated "
                         "positions [m] (default sim.replay.FIELD_MARGIN_M)")
    sn.add_argument("--entry", choices=("appear", "walk-in"), default="appear",
                    help="people appear at their first annotated frame (default) or walk in along their first "
                         "segment before it (walk-in/1, not recorded motion; docs/SOCNAV.md)")
    sn.add_argument("--walk-in-s", type=float, default=None,
                    help="walk-in only: the longest walk-in [s] (default sim.replay.WALK_IN_MAX_S)")
    sn.add_argument("--workers", type=int, default=1)
    sn.add_argument("--json", action="store_true", help="print one summary object")
    sn.add_argument("--out", default=None, metavar="DIR",
                    help="write socnav-episodes.jsonl/.csv, socnav-summary.json and socnav-paths.png here")

    golden = sub.add_parser("golden", help="record or check the behaviour golden set (refactors must keep it)")
    golden.add_argument("action", choices=["record", "check", "sensitivity"])
    golden.add_argument("--planner", default="peek",
                        help="sensitivity: the planner whose commands are re-planned with the robot nudged 1e-12 m")
    golden.add_argument("--dir", default=None, help="golden set folder (default tests/golden)")
    golden.add_argument("--raw", action="store_true", help="the planner alone: no governor and the planner's failsafe=0 (default: the shipped stack, planner + governor as serve runs them)")
    return parser


def _load(spec: str) -> Handler:
    module_name, func = spec.split(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name and module_name.startswith(exc.name):
            raise UsageError(f"this command is not available yet ({module_name} missing)") from None
        raise
    handler: Handler = getattr(module, func)
    return handler


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return _load(HANDLERS[args.command])(args)
    except UsageError as exc:
        print(f"peekpass {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # Output piped into a command that stopped reading (e.g. ``| head``).
        sys.stderr.close()
        return 0


"""``peekpass socnav``: the robot in place of real recorded people (SocNavBench's protocol).

Biswas et al., "SocNavBench: A Grounded Simulation Testing Framework for
Evaluating Social Navigation" (2021), replay real pedestrians (ETH/UCY) and
have the robot take the place of one of them, judged against what that person
did. Here (``sim.replay``):

- **episodes**: the recording's people whose first and last positions are at
  least ``--min-length-m`` apart (default 6 m) and who are tracked at least
  ``MIN_TRACKED_S`` (8 s), in id order (files in the order given), from offset
  ``--first-episode``, ``--episodes`` of them (default: all the rest);
- **the robot** starts at that person's first position at their first time,
  facing their second position, at rest, and heads for their last position
  (reached within ``GOAL_TOLERANCE_M``, 0.5 m); the person is removed from the
  replay; the time limit is ``TIME_FACTOR`` (3) times their tracked duration;
- **everyone else** is replayed as recorded and does **not react to the
  robot** (``PROTOCOL``, printed with every result);
- **the stack** is the shipped one (planner + governor, ``run_episode``'s
  default) with the ``cv`` predictor for the planners that predict; an episode
  ends as ``run_episode``'s do (``sim.backend``: a wall or a human contact with
  the robot moving ends it as ``collision``; a person walking into the robot at
  rest does not);
- **measures** per episode and per planner: success, ``at_fault_contacts``
  (the robot's velocity towards the person at least 0.1 m/s at the first step
  of the contact: a replayed person who walks into a robot that is standing or
  moving away is not the robot's fault), ``at_rest_contacts``,
  ``other_moving_contacts``, personal-space entries, minimum distance, jerk,
  and time to goal and path length as **ratios to the replaced person's**
  (tracked duration; length of their recorded polyline), over successes only.

``--outside-field unseen`` runs the protocol variant ``unseen-field/1``
(docs/SOCNAV.md): the robot's sensors see nothing outside the recording's
annotated field (its annotated positions' convex hull grown by
``--field-margin-m``); the default, ``visible``, is ``visible-plaza/1``, the
protocol above unchanged. ``--entry walk-in`` adds ``walk-in/1`` to either
(``sim.replay.walk_in``): every replayed person walks in along their first
segment, for at most ``--walk-in-s``, before their first annotated frame, a
motion that is the protocol's, not recorded; the default, ``appear``, keeps
people appearing at their first frame. Every row and summary records the
variant.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from experiments.episode import run_episode
from experiments.errors import UsageError
from planner.registry import PLANNERS, uses_predictor
from sim.replay import (
    ENTRIES,
    FIELD_MARGIN_M,
    OUTSIDE_FIELD,
    PROTOCOL_VARIANTS,
    WALK_IN_MAX_S,
    WALK_IN_NOTE,
    WALK_IN_VARIANT,
    Recording,
    ReplayError,
    plaza_offset,
    plaza_scenario,
    read_recording,
)
from sim.scene import Track

#: Planners run by default: the peek family and the paper's baselines.
DEFAULT_PLANNERS: tuple[str, ...] = ("peek", "blind", "nopeek", "cadrl", "psmm", "hateb")
#: The predictor of the planners that take one.
PREDICTOR = "cv"
#: Shortest straight start-to-goal distance of an episode's person [m] (``--min-length-m``).
DEFAULT_MIN_LENGTH_M = 6.0
#: Shortest tracked duration of an episode's person [s].
MIN_TRACKED_S = 8.0
#: Time limit as a multiple of the replaced person's duration.
TIME_FACTOR = 3.0
#: Goal tolerance [m].
GOAL_TOLERANCE_M = 0.5
#: Episodes drawn in the path figure (the first of the selection).
PLOT_EPISODES = 4
#: Said with every result: the protocol's one big difference from real people.
PROTOCOL = (
    "replayed people do not react to the robot: they walk as recorded, through the robot if it is in their way "
    "(SocNavBench protocol); a contact is at fault only when the robot drove into the person (>= 0.1 m/s towards them)"
)
#: Summary keys (besides counts) and the per-episode measures they summarise.
SUMMED = ("at_fault_contacts", "at_rest_contacts", "other_moving_contacts", "personal_space_violations")


@dataclass(frozen=True)
class Variant:
    """Which protocol variant runs: the plaza outside the field ``visible`` or ``unseen``; people appear or walk in.

    Attributes:
        outside_field: ``visible`` (``visible-plaza/1``) or ``unseen`` (``unseen-field/1``).
        field_margin_m: how far the field reaches beyond the annotated positions' hull [m]
            (used with ``unseen`` only).
        entry: ``appear`` (at the first annotated frame) or ``walk-in`` (``walk-in/1``).
        walk_in_max_s: the walk-in's cap [s] (used with ``walk-in`` only).
    """

    outside_field: str = "visible"
    field_margin_m: float = FIELD_MARGIN_M
    entry: str = "appear"
    walk_in_max_s: float = WALK_IN_MAX_S

    @property
    def name(self) -> str:
        """The variant's name (``visible-plaza/1``, ``unseen-field/1``, ``unseen-field/1+walk-in/1``, ...)."""
        base = PROTOCOL_VARIANTS[self.outside_field]
        return f"{base}+{WALK_IN_VARIANT}" if self.entry == "walk-in" else base

    @property
    def protocol(self) -> str:
        """The protocol's text said with every result (``PROTOCOL``, and the walk-in's note with ``walk-in``)."""
        if self.entry != "walk-in":
            return PROTOCOL
        return f"{PROTOCOL}; {WALK_IN_NOTE.format(cap=self.walk_in_max_s)}"

    def record(self) -> dict[str, Any]:
        """What every row and summary records of the variant."""
        unseen = self.outside_field == "unseen"
        walks = self.entry == "walk-in"
        return {"protocol_variant": self.name, "outside_field": self.outside_field,
                "field_margin_m": float(self.field_margin_m) if unseen else None,
                "entry": self.entry, "walk_in_max_s": float(self.walk_in_max_s) if walks else None}


#: The protocol as shipped (the default of ``peekpass socnav``).
VISIBLE = Variant()


@dataclass(frozen=True)
class Episode:
    """One selected episode: a person of a recording the robot replaces.

    Attributes:
        index: position in the selection (from 0, before ``--first-episode``).
        data: the recording's path.
        ped_id: the person.
    """

    index: int
    data: str
    ped_id: int


@lru_cache(maxsize=8)
def _recording(path: str) -> Recording:
    return read_recording(path)


def eligible(track: Track, min_length_m: float = DEFAULT_MIN_LENGTH_M) -> bool:
    """Whether a person makes an episode: start and goal ``min_length_m`` apart, tracked ``MIN_TRACKED_S``."""
    return track.displacement_m >= min_length_m - 1e-9 and track.duration_s >= MIN_TRACKED_S - 1e-9


def select_episodes(
    paths: Sequence[str], *, min_length_m: float = DEFAULT_MIN_LENGTH_M, first: int = 0, count: int | None = None
) -> list[Episode]:
    """The deterministic selection: eligible people file by file in id order, from ``first``, ``count`` of them.

    Raises:
        sim.replay.ReplayError: a file that cannot be read.
    """
    chosen: list[Episode] = []
    index = 0
    for path in paths:
        for track in _recording(path).tracks:
            if eligible(track, min_length_m):
                chosen.append(Episode(index, path, track.ped_id))
                index += 1
    tail = chosen[first:]
    return tail if count is None else tail[:count]


def episode_scenario(episode: Episode, variant: Variant = VISIBLE) -> Any:
    """The episode's ``sim.scene.Scenario`` under the protocol variant (``sim.replay.plaza_scenario``)."""
    return plaza_scenario(_recording(episode.data), episode.ped_id, time_factor=TIME_FACTOR,
                          goal_tolerance_m=GOAL_TOLERANCE_M, outside_field=variant.outside_field,
                          field_margin_m=variant.field_margin_m, entry=variant.entry,
                          walk_in_max_s=variant.walk_in_max_s)


def run_one(
    episode: Episode, planner: str, predictor: str | None = PREDICTOR, variant: Variant = VISIBLE
) -> dict[str, Any]:
    """Run one episode with the shipped stack; a plain row (the robot's path under ``path_xy``)."""
    rec = _recording(episode.data)
    me = rec.track(episode.ped_id)
    scenario = episode_scenario(episode, variant)
    start = time.perf_counter()
    result = run_episode(
        scenario, planner, seed=scenario.seed, panic=False,
        predictor=predictor if uses_predictor(planner) else None,
    )
    m = result.metrics
    success = bool(m["success"])
    ttg = m["time_to_goal_s"]
    offset = np.asarray(plaza_offset(rec)[0])
    path = result.trajectory[:, :2] - offset
    return {
        "scene": rec.name,
        "episode": episode.index,
        "ped_id": episode.ped_id,
        "planner": planner,
        "predictor": m.get("predictor"),
        "stack": m["stack"],
        **variant.record(),
        "outcome": m["outcome"],
        "success": success,
        "at_fault_contacts": int(m["at_fault_contacts"]),
        "at_rest_contacts": int(m["at_rest_contacts"]),
        "other_moving_contacts": int(m["other_moving_contacts"]),
        "collisions_wall": int(m["collisions_wall"]),
        "personal_space_violations": int(m["personal_space_violations"]),
        "min_distance_m": m["min_distance_m"],
        "jerk": float(m["jerk"]),
        "time_to_goal_s": ttg,
        "human_time_s": round(me.duration_s, 4),
        "time_to_goal_ratio": round(float(ttg) / me.duration_s, 4) if success and ttg is not None else None,
        "path_length_m": round(float(m["path_length_m"]), 4),
        "human_path_length_m": round(me.path_length_m, 4),
        "path_length_ratio": round(float(m["path_length_m"]) / me.path_length_m, 4) if success else None,
        "elapsed_s": m["elapsed_s"],
        "governor_clips": m.get("governor_clips"),
        "wall_s": round(time.perf_counter() - start, 3),
        "path_xy": np.round(path, 3).tolist(),
    }


def _median(values: list[float]) -> float | None:
    return float(np.median(values)) if values else None


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


def summarise(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """One planner's episodes in summary (ratios over successes only)."""
    n = len(rows)
    wins = [r for r in rows if r["success"]]
    t_ratio = [float(r["time_to_goal_ratio"]) for r in wins]
    p_ratio = [float(r["path_length_ratio"]) for r in wins]
    dist = [float(r["min_distance_m"]) for r in rows if r["min_distance_m"] is not None]
    outcomes: dict[str, int] = {}
    for r in rows:
        outcomes[str(r["outcome"])] = outcomes.get(str(r["outcome"]), 0) + 1
    out: dict[str, Any] = {
        "episodes": n,
        "successes": len(wins),
        "success_rate": len(wins) / n if n else None,
        "outcomes": dict(sorted(outcomes.items())),
    }
    for key in SUMMED:
        out[key] = int(sum(int(r[key]) for r in rows))
    out["episodes_with_at_fault_contact"] = sum(1 for r in rows if r["at_fault_contacts"] > 0)
    out["time_to_goal_ratio"] = _mean(t_ratio)
    out["time_to_goal_ratio_median"] = _median(t_ratio)
    out["path_length_ratio"] = _mean(p_ratio)
    out["path_length_ratio_median"] = _median(p_ratio)
    out["min_distance_m"] = min(dist) if dist else None
    out["min_distance_m_median"] = _median(dist)
    out["jerk"] = _mean([float(r["jerk"]) for r in rows])
    return out


def summary(
    rows: Sequence[dict[str, Any]], planners: Sequence[str], data: Sequence[str], variant: Variant = VISIBLE
) -> dict[str, Any]:
    """The whole run: protocol and its variant, data, and one summary per planner (``planners`` map)."""
    return {
        "protocol": variant.protocol,
        **variant.record(),
        "data": [Path(p).name for p in data],
        "stack": "shipped",
        "predictor": PREDICTOR,
        "episodes": len({(r["scene"], r["ped_id"]) for r in rows}),
        "planners": {p: summarise([r for r in rows if r["planner"] == p]) for p in planners},
    }


def _key(row: dict[str, Any]) -> tuple[str, int, str]:
    return (str(row["scene"]), int(row["ped_id"]), str(row["planner"]))


def _same_variant(row: dict[str, Any], variant: Variant) -> bool:
    """Whether a stored row ran under ``variant`` (rows from before a flag ran its default: visible, appear)."""
    return all(row.get(k, VISIBLE.record()[k]) == v for k, v in variant.record().items())


def _results(tasks: list[tuple[Episode, str]], workers: int, variant: Variant) -> Iterator[dict[str, Any]]:
    if workers <= 1:
        yield from (run_one(e, p, variant=variant) for e, p in tasks)
        return
    from joblib import Parallel, delayed

    parallel = Parallel(n_jobs=workers, backend="loky", return_as="generator_unordered")
    yield from parallel(delayed(run_one)(e, p, variant=variant) for e, p in tasks)


def plot_paths(rows: Sequence[dict[str, Any]], episodes: Sequence[Episode], path: Path) -> None:
    """The robot's paths (one colour per planner) over the recorded people, one panel per episode.

    Grey: everyone else's recorded track over the episode's time window; black
    dashed: the replaced person's, from the dot (start) to the star (goal); a cross
    marks where an episode ended in a collision.
    """
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    from experiments.sweeps.plots import COLOURS  # start-up cost: matplotlib, for the plot only

    shown = list(episodes)[:PLOT_EPISODES]
    if not shown:
        return
    fig = Figure(figsize=(4.2 * len(shown), 4.4), layout="constrained")
    axes = fig.subplots(1, len(shown), squeeze=False)[0]
    for ax, ep in zip(axes, shown, strict=True):
        rec = _recording(ep.data)
        me = rec.track(ep.ped_id)
        t_end = me.start_s + TIME_FACTOR * me.duration_s
        for other in rec.tracks:
            if other.ped_id == ep.ped_id:
                continue
            keep = (other.t_s >= me.start_s) & (other.t_s <= t_end)
            if keep.sum() >= 2:
                ax.plot(*other.xy_m[keep].T, color="0.75", lw=0.8)
        ax.plot(*me.xy_m.T, "k--", lw=1.2, label="replaced person")
        ax.plot(*me.xy_m[0], "ko", ms=5, label="start")
        ax.plot(*me.xy_m[-1], "k*", ms=9, label="goal")
        for row in rows:
            if (row["scene"], row["ped_id"]) != (rec.name, ep.ped_id):
                continue
            xy = np.asarray(row["path_xy"])
            colour = COLOURS.get(str(row["planner"]))
            ax.plot(xy[:, 0], xy[:, 1], lw=1.4, color=colour, label=str(row["planner"]))
            if row["outcome"] == "collision":
                ax.plot(xy[-1, 0], xy[-1, 1], "x", color=colour, ms=9, mew=2)
        ax.set_title(f"{rec.name} person {ep.ped_id}", fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=min(8, len(labels)), fontsize=8, frameon=False)
    fig.suptitle("robot paths among replayed people (who do not react to the robot)", fontsize=10)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)


def _planners(text: str | None) -> list[str]:
    names = list(DEFAULT_PLANNERS) if not text else [p.strip() for p in text.split(",") if p.strip()]
    unknown = [p for p in names if p not in PLANNERS]
    if unknown or not names:
        raise UsageError(f"unknown planner {', '.join(unknown) or '(none)'}; valid planners: {', '.join(PLANNERS)}")
    return names


def _load_rows(path: Path) -> list[dict[str, Any]]:
    """Rows already in ``socnav-episodes.jsonl`` (a run stopped midway goes on from them)."""
    if not path.is_file():
        return []
    rows = []
    for line in path.read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except ValueError:
            continue  # a line cut short by a kill
    return rows


def _write_csv(rows: Sequence[dict[str, Any]], path: Path) -> None:
    cols = [k for k in rows[0] if k != "path_xy"] if rows else []
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=cols, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)


def _print_table(result: dict[str, Any]) -> None:
    print(f"protocol: {result['protocol']}")
    margin = "" if result["field_margin_m"] is None else f", field margin {result['field_margin_m']:g} m"
    cap = "" if result["walk_in_max_s"] is None else f", at most {result['walk_in_max_s']:g} s"
    print(f"variant: {result['protocol_variant']} (outside the annotated field: {result['outside_field']}{margin}; "
          f"entry: {result['entry']}{cap})")
    print(f"data: {', '.join(result['data'])}; stack: shipped; predictor: {result['predictor']}; "
          f"episodes: {result['episodes']}")
    cols = ("success_rate", "at_fault_contacts", "at_rest_contacts", "other_moving_contacts",
            "personal_space_violations", "time_to_goal_ratio", "time_to_goal_ratio_median",
            "path_length_ratio", "min_distance_m", "jerk")
    print("planner  " + "  ".join(cols))
    for name, s in result["planners"].items():
        cells = [("-" if s[c] is None else f"{s[c]:.3f}" if isinstance(s[c], float) else str(s[c])) for c in cols]
        print(f"{name:<8} " + "  ".join(f"{v:>{len(c)}}" for v, c in zip(cells, cols, strict=True)))


def variant_from_args(args: argparse.Namespace) -> Variant:
    """The protocol variant of ``--outside-field``, ``--field-margin-m``, ``--entry`` and ``--walk-in-s``.

    A parameter flag is used by its own variant only: ``--field-margin-m`` with
    ``--outside-field unseen``, ``--walk-in-s`` with ``--entry walk-in``; given
    with the other choice it is an error whatever its value.

    Raises:
        app.cli.UsageError: an unknown choice, a flag given where it has no use, or a number out of range.
    """
    if args.outside_field not in OUTSIDE_FIELD:
        raise UsageError(f"--outside-field must be one of {', '.join(OUTSIDE_FIELD)}, got {args.outside_field!r}")
    if args.entry not in ENTRIES:
        raise UsageError(f"--entry must be one of {', '.join(ENTRIES)}, got {args.entry!r}")
    if args.field_margin_m is not None and args.outside_field != "unseen":
        raise UsageError("--field-margin-m is used with --outside-field unseen only (the visible plaza has no field)")
    if args.walk_in_s is not None and args.entry != "walk-in":
        raise UsageError("--walk-in-s is used with --entry walk-in only (people who appear do not walk in)")
    margin = FIELD_MARGIN_M if args.field_margin_m is None else float(args.field_margin_m)
    if not margin >= 0:
        raise UsageError(f"--field-margin-m must be >= 0, got {margin:g}")
    cap = WALK_IN_MAX_S if args.walk_in_s is None else float(args.walk_in_s)
    if not cap > 0:
        raise UsageError(f"--walk-in-s must be > 0, got {cap:g}")
    return Variant(args.outside_field, margin, args.entry, cap)


def cli_socnav(args: argparse.Namespace) -> int:
    """``peekpass socnav``: the selected episodes for every planner; a summary (``--json``: one object).

    Raises:
        app.cli.UsageError: unreadable data, an unknown planner or a bad number.
    """
    from tqdm import tqdm

    paths = [p for p in str(args.data).split(",") if p]
    planners = _planners(args.planners)
    if args.episodes is not None and args.episodes < 1:
        raise UsageError(f"--episodes must be >= 1, got {args.episodes}")
    if args.first_episode < 0:
        raise UsageError(f"--first-episode must be >= 0, got {args.first_episode}")
    if not args.min_length_m >= 0:
        raise UsageError(f"--min-length-m must be >= 0, got {args.min_length_m}")
    variant = variant_from_args(args)
    try:
        episodes = select_episodes(paths, min_length_m=args.min_length_m, first=args.first_episode,
                                   count=args.episodes)
    except ReplayError as exc:
        raise UsageError(str(exc)) from None
    if not episodes:
        raise UsageError("no episode: no recorded person is far and long enough from --first-episode on "
                         f"(start-goal >= {args.min_length_m:g} m, tracked >= {MIN_TRACKED_S:g} s)")
    out = Path(args.out) if args.out else None
    log = out / "socnav-episodes.jsonl" if out else None
    if out:
        out.mkdir(parents=True, exist_ok=True)
    wanted = {(_recording(e.data).name, e.ped_id, p) for e in episodes for p in planners}
    rows = [r for r in (_load_rows(log) if log else []) if _key(r) in wanted and _same_variant(r, variant)]
    done = {_key(r) for r in rows}
    tasks = [(e, p) for e in episodes for p in planners if (_recording(e.data).name, e.ped_id, p) not in done]
    print(f"peekpass socnav: {len(episodes)} episodes x {len(planners)} planners"
          f" ({len(tasks)} to run); {variant.name}; {variant.protocol}", file=sys.stderr)
    bar = tqdm(total=len(tasks), unit="episode", file=sys.stderr, disable=None)
    for row in _results(tasks, max(1, int(args.workers or 1)), variant):
        rows.append(row)
        if log:
            with log.open("a") as handle:
                handle.write(json.dumps(row) + "\n")
        bar.update(1)
    bar.close()
    order = {(_recording(e.data).name, e.ped_id): e.index for e in episodes}
    rows.sort(key=lambda r: (order[(r["scene"], r["ped_id"])], planners.index(r["planner"])))
    result = summary(rows, planners, paths, variant)
    if out:
        _write_csv(rows, out / "socnav-episodes.csv")
        (out / "socnav-summary.json").write_text(json.dumps(result, indent=1, sort_keys=True) + "\n")
        plot_paths(rows, episodes, out / "socnav-paths.png")
    if args.json:
        print(json.dumps(result, sort_keys=True))
    else:
        _print_table(result)
    return 0

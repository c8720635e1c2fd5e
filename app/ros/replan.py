"""``peekpass replan-rosbag BAG_DIR --planner NAME``: the planner on a robot's recorded ROS 2 bag.

The bag (rosbag2, read with ``rosbags``; ``people_msgs`` registered) must hold
a ``sensor_msgs/LaserScan`` and a ``nav_msgs/Odometry`` topic; person tracks
(``people_msgs/People`` or a ``geometry_msgs/PoseArray``, ``--people-topic``)
are optional: without them the people come from the lidar tracker on the
bag's scans (``drivers.ros.people``; ``--people none``: nobody). Its
messages are fed, in the bag's order, to the same ``ObservationBuilder`` as
the live ``ros`` backend uses, and the planner ticks at ``tick_hz`` of bag
time; each tick sees only the messages logged up to it (causal). The same
rules as on the live link hold a tick: a scan or odometry older than
``stale_after_s`` (a gap in the bag) gives a ``HOLD`` tick with zero velocity;
a message whose stamp goes back from its topic's previous one is dropped
(out of order) and counted. A replay has no operator, so a hold ends on its
own once fresh data arrives (the summary counts the held ticks).

The goal, in the odometry frame, is ``--goal X,Y`` or else where the bag's
odometry ends (the place the robot was driven to). ``--json`` prints one line
per tick, ``{"t", "v", "omega", "label", "tracks": [{"id", "x", "y", "vx",
"vy"}]}`` (seconds since the bag's first message, odometry frame), then one
summary line; ``--record OUT.mcap`` writes the ticks as a recording that
``peekpass replay`` shows.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from app.ros.bag import typestore
from app.settings import Settings
from backend import DriveState, DriveStatus
from drivers.ros.health import StreamClock
from drivers.ros.messages import MessageError, parse_odom, parse_people, parse_scan, plain
from drivers.ros.observation import NotReady, ObservationBuilder
from drivers.ros.people import PEOPLE_SOURCES, PeopleSource, people_source
from experiments.errors import UsageError
from planner.registry import UnknownPlannerError, make_planner
from planner.state import Maneuver, Observation, Planner, PlanResult
from recording.frames import FrameEncoder
from recording.metadata import file_metadata
from recording.recorder import FileSpec, Recorder
from recording.snapshot import Snapshot, planner_params, predictor_name

#: ``--json``'s label of a tick the link rules held
HOLD = "HOLD"
SCAN_TYPE = "sensor_msgs/msg/LaserScan"
ODOM_TYPE = "nav_msgs/msg/Odometry"
PEOPLE_TYPES = {"people_msgs/msg/People": "people_msgs/People", "geometry_msgs/msg/PoseArray": "geometry_msgs/PoseArray"}


@dataclass(frozen=True)
class BagTick:
    """One planner tick on the bag.

    Attributes:
        t_s: bag time since its first message [s].
        v_mps, omega_radps: the command; ``label``: the maneuver, or ``HOLD``.
        reason: why it held (or the planner's reason), empty when all is well.
        obs: the observation planned on (None on a hold); ``plan``: the planner's result.
    """

    t_s: float
    v_mps: float
    omega_radps: float
    label: str
    reason: str
    obs: Observation | None
    plan: PlanResult

    def as_dict(self) -> dict[str, Any]:
        tracks = [] if self.obs is None else [
            {"id": int(h.track_id), "x": float(h.position_W[0]), "y": float(h.position_W[1]),
             "vx": float(h.velocity_W[0]), "vy": float(h.velocity_W[1])} for h in self.obs.tracks]
        return {"t": round(self.t_s, 6), "v": self.v_mps, "omega": self.omega_radps, "label": self.label,
                "tracks": tracks}


@dataclass
class BagSummary:
    """What a replan of a bag saw (the ``--json`` summary line); ``people_source``: where the
    tracks came from (``topic``, ``tracker`` or ``none``)."""

    bag: str
    planner: str
    goal: list[float]
    people_source: str = "tracker"
    ticks: int = 0
    held_ticks: int = 0
    scans: int = 0
    odoms: int = 0
    people: int = 0
    out_of_order: int = 0
    clock_jumps: int = 0
    malformed: int = 0
    gaps: list[list[float]] = field(default_factory=list)
    labels: dict[str, int] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {"summary": True, **self.__dict__}


def _messages(bag_dir: Path, wanted: dict[str, str], store: Any) -> Iterator[tuple[str, int, Any]]:
    """``(topic, log time [ns], message as dicts)`` of the wanted topics, in the bag's order."""
    from rosbags.rosbag2 import Reader

    with Reader(bag_dir) as reader:
        conns = [c for c in reader.connections if c.topic in wanted]
        for conn, t_ns, raw in reader.messages(connections=conns):
            yield conn.topic, int(t_ns), plain(store.deserialize_cdr(raw, conn.msgtype))


def bag_topics(bag_dir: Path) -> dict[str, str]:
    """Topic -> message type of a bag. Raises: rosbags' ``ReaderError`` for a folder that is not a bag."""
    from rosbags.rosbag2 import Reader

    with Reader(bag_dir) as reader:
        return {c.topic: c.msgtype for c in reader.connections}


def _final_odom(bag_dir: Path, odom_topic: str, store: Any) -> list[float]:
    last = None
    for _, _, msg in _messages(bag_dir, {odom_topic: ODOM_TYPE}, store):
        last = msg
    if last is None:
        raise ValueError(f"{bag_dir}: no messages on {odom_topic}")
    odom = parse_odom(last)
    return [odom.x_m, odom.y_m]


def replan_rosbag(
    bag_dir: str | Path,
    planner_name: str,
    scan_topic: str = "/scan",
    odom_topic: str = "/odom",
    people_topic: str | None = None,
    goal: tuple[float, float] | None = None,
    tick_hz: float = 10.0,
    stale_after_s: float = 0.5,
    clock_jump_s: float = 1.0,
    on_tick: Callable[[BagTick, Planner], None] | None = None,
    planner: Planner | None = None,
    people: str | PeopleSource = "tracker",
) -> tuple[list[BagTick], BagSummary]:
    """Tick ``planner_name`` over the bag (module docstring); returns the ticks and the summary.

    ``people`` finds people in the scans when ``people_topic`` is None: ``"tracker"`` (the
    lidar tracker), ``"none"`` (nobody) or any ``drivers.ros.people.PeopleSource`` (the seam
    the live backend has too).

    Raises:
        ValueError: the bag lacks the scan or odometry topic (or they have other types), or
            ``tick_hz`` is not positive.
        planner.registry.UnknownPlannerError: no such planner.
    """

    if not tick_hz > 0.0:
        raise ValueError(f"tick_hz must be > 0, got {tick_hz}")
    if isinstance(people, str) and people not in PEOPLE_SOURCES:
        raise ValueError(f"unknown people source {people!r}; valid: {', '.join(PEOPLE_SOURCES)}")
    bag = Path(bag_dir)
    types = bag_topics(bag)
    for topic, kind in ((scan_topic, SCAN_TYPE), (odom_topic, ODOM_TYPE)):
        if types.get(topic) != kind:
            found = ", ".join(f"{t} ({k})" for t, k in sorted(types.items())) or "none"
            raise ValueError(f"{bag}: needs {topic} of type {kind}; the bag has {found}")
    people_kind = None
    if people_topic is not None:
        if types.get(people_topic) not in PEOPLE_TYPES:
            raise ValueError(f"{bag}: {people_topic} is not a people_msgs/People or geometry_msgs/PoseArray topic")
        people_kind = PEOPLE_TYPES[types[people_topic]]
    store = typestore("humble")
    goal_xy = list(goal) if goal is not None else _final_odom(bag, odom_topic, store)
    planner = planner if planner is not None else make_planner(planner_name)
    planner.reset()
    source = "topic" if people_topic else people if isinstance(people, str) else "custom"
    builder = ObservationBuilder(people_source=people if not isinstance(people, str)
                                 else people_source("none" if people_topic else people))
    clocks = {scan_topic: StreamClock(scan_topic, stale_after_s, clock_jump_s),
              odom_topic: StreamClock(odom_topic, stale_after_s, clock_jump_s)}
    summary = BagSummary(bag=str(bag), planner=planner_name, goal=[float(v) for v in goal_xy], people_source=source)
    ticks: list[BagTick] = []
    wanted = {scan_topic: SCAN_TYPE, odom_topic: ODOM_TYPE} | ({people_topic: types[people_topic]}
                                                              if people_topic else {})
    period_ns = int(round(1e9 / tick_hz))
    t0_ns: int | None = None
    next_tick: int | None = None
    last_scan_ns: int | None = None
    labels: Counter[str] = Counter()

    def tick(t_ns: int) -> None:
        assert t0_ns is not None
        now_s = t_ns * 1e-9
        held = [r for r in (c.stale(now_s) for c in clocks.values()) if r]
        obs = None
        if not held:
            try:
                obs = builder.build(goal_W=np.asarray(goal_xy))
            except NotReady as exc:
                held = [str(exc)]
        if obs is None:
            plan = PlanResult.stopped("; ".join(held))
            result = BagTick((t_ns - t0_ns) * 1e-9, 0.0, 0.0, HOLD, plan.reason, None, plan)
            summary.held_ticks += 1
        else:
            plan = planner.plan(obs)
            finite = plan.command.is_finite()
            result = BagTick((t_ns - t0_ns) * 1e-9, plan.command.v_mps if finite else 0.0,
                             plan.command.omega_radps if finite else 0.0,
                             str(plan.maneuver) if finite else str(Maneuver.STOP), plan.reason, obs, plan)
        labels[result.label] += 1
        ticks.append(result)
        if on_tick is not None:
            on_tick(result, planner)

    for topic, t_ns, msg in _messages(bag, wanted, store):
        if t0_ns is None:
            t0_ns = t_ns
            next_tick = t_ns + period_ns
        assert next_tick is not None
        while next_tick < t_ns:  # a tick sees the messages logged at its own time
            tick(next_tick)
            next_tick += period_ns
        try:
            if topic == scan_topic:
                value: Any = parse_scan(msg)
            elif topic == odom_topic:
                value = parse_odom(msg)
            else:
                assert people_kind is not None
                value = parse_people(msg, people_kind)
        except MessageError:
            summary.malformed += 1
            continue
        clk = clocks.get(topic)
        if clk is not None:
            jump = clk.check(value.stamp_s, t_ns * 1e-9)
            if jump and value.stamp_s < clk.last_stamp_s:
                summary.out_of_order += 1  # dropped: later messages compare with the newest stamp
                continue
            clk.record(value.stamp_s, t_ns * 1e-9)
            if jump:
                summary.clock_jumps += 1
        try:
            if topic == scan_topic:
                if last_scan_ns is not None and (t_ns - last_scan_ns) * 1e-9 > stale_after_s:
                    summary.gaps.append([round((last_scan_ns - (t0_ns or 0)) * 1e-9, 6),
                                         round((t_ns - (t0_ns or 0)) * 1e-9, 6)])
                last_scan_ns = t_ns
                builder.add_scan(value)
                summary.scans += 1
            elif topic == odom_topic:
                builder.add_odom(value)
                summary.odoms += 1
            else:
                builder.add_people(value)
                summary.people += 1
        except (MessageError, NotReady):
            summary.malformed += 1
    summary.ticks = len(ticks)
    summary.labels = dict(sorted(labels.items()))
    return ticks, summary


class BagRecorder:
    """Records replan-rosbag ticks to MCAP like a headless run (``peekpass replay`` shows them).

    Args:
        path: the ``.mcap`` file (overwritten); ``bag``: the bag's name for the metadata.
    """

    def __init__(self, path: Path, bag: str) -> None:
        self.path = Path(path)
        self.bag = bag
        self.settings = Settings(viser=False, store=False)
        self.recorder = Recorder(self.settings)
        self._encoder = FrameEncoder(self.settings)
        self._seq = 0
        self._t0_s = time.time()

    def __call__(self, result: BagTick, planner: Planner) -> None:
        self._seq += 1
        params = planner_params(planner)
        name = str(planner.name)
        if self._seq == 1:
            self.recorder.open(FileSpec("rosbag", self.path, file_metadata(
                scenario=f"rosbag:{self.bag}", seed=None, planner=name,
                predictor=predictor_name(planner, result.plan), params=params, source="replan-rosbag")))
        faults = (result.reason,) if result.label == HOLD else ()
        snap = Snapshot(
            seq=self._seq, wall_s=self._t0_s + result.t_s, obs=result.obs, plan=result.plan, decision=None,
            mode="auto", estop=False,
            drive=DriveStatus(state=DriveState.FAULT if faults else DriveState.READY, faults=faults),
            faults=faults, mission=None, metrics={}, params=params, params_version=1, planner=name,
            predictor=predictor_name(planner, result.plan), scenario=f"rosbag:{self.bag}", truth={},
        )
        self.recorder.submit(self._encoder.encode(snap, None), block=True)

    def close(self) -> None:
        self.recorder.close()


def _goal(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise UsageError(f"--goal must be X,Y in metres, got {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise UsageError(f"--goal must be finite, got {text!r}")
    return (x, y)


def cli_replan(args: argparse.Namespace) -> int:
    """``peekpass replan-rosbag``: tick the planner over the bag; print per tick (``--json``) and a summary."""
    from rosbags.rosbag2 import ReaderError

    bag = Path(args.bag_dir)
    if not bag.is_dir():
        raise UsageError(f"no such bag folder: {bag}")
    recorder = BagRecorder(Path(args.record), bag.name) if args.record else None

    def on_tick(result: BagTick, planner: Planner) -> None:
        if args.json:
            print(json.dumps(result.as_dict(), allow_nan=False))
        if recorder is not None:
            recorder(result, planner)

    try:
        _, summary = replan_rosbag(bag, args.planner, scan_topic=args.scan_topic, odom_topic=args.odom_topic,
                                   people_topic=args.people_topic, goal=_goal(args.goal), tick_hz=args.tick_hz,
                                   people=args.people, on_tick=on_tick)
    except (ValueError, ReaderError, UnknownPlannerError) as exc:
        raise UsageError(str(exc)) from None
    finally:
        if recorder is not None:
            recorder.close()
    if args.json:
        print(json.dumps(summary.as_dict(), allow_nan=False))
    else:
        labels = ", ".join(f"{k} {v}" for k, v in summary.labels.items())
        print(f"{summary.bag}: {summary.ticks} ticks with {summary.planner!r} ({labels}); "
              f"{summary.scans} scans, {summary.odoms} odometry, {summary.people} tracks messages; "
              f"{summary.out_of_order} out of order, {len(summary.gaps)} gaps, goal {summary.goal}")
    if recorder is not None:
        print(f"peekpass replan-rosbag: recorded to {args.record}; replay it with: peekpass replay {args.record}",
              file=sys.stderr)
    return 0

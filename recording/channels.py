"""The recording's channels: topics, Foxglove schemas and rates, in one place.

Runs of the peek-and-pass planner (Sharma & How, "Look Before You Leap") are
recorded to MCAP through the Foxglove SDK. Each channel is created once per
``foxglove.Context``; an MCAP file (``foxglove.open_mcap``) and the live
Foxglove WebSocket server (``foxglove.start_server``) are sinks of that
context, so both get exactly the same messages. docs/RECORDING.md lists every
topic with its rate; ``TOPICS`` is that list as data (the docs test reads it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import foxglove
from foxglove.channels import (
    FrameTransformChannel,
    GridChannel,
    LaserScanChannel,
    SceneUpdateChannel,
)

#: how often a channel gets a message
Rate = Literal["tick", "change", "event"]


@dataclass(frozen=True)
class Topic:
    """One recorded channel.

    Attributes:
        name: the MCAP topic.
        schema: Foxglove schema name, or ``json`` for a JSON channel.
        rate: ``tick`` (one message every control tick), ``change`` (first tick
            of a file and whenever the content changes) or ``event`` (when it happens).
        what: one line for the docs.
    """

    name: str
    schema: str
    rate: Rate
    what: str


SCENE = Topic("/scene", "foxglove.SceneUpdate", "tick",
              "robot, goal, seen humans, simulator truth, predicted samples, Psi, candidates "
              "(coloured by cost), chosen plan; one entity each, replaced every tick")
TF = Topic("/tf", "foxglove.FrameTransform", "tick", "robot pose: `world` -> `base_link`")
LASER = Topic("/laser", "foxglove.LaserScan", "tick",
              "the 2D lidar hits, binned to 1 degree in `base_link` (nearest hit per bin)")
COSTMAP = Topic("/planner/costmap", "foxglove.Grid", "change",
                "the planner's costmap: `cost` (p_coll^0 x 255) and `occupied` (uint8) per cell")
VISIBILITY = Topic("/planner/visibility", "foxglove.Grid", "change",
                   "Y(t): `visible` = 255 where the sensors see the cell now")
PLAN = Topic("/planner/plan", "json", "tick",
             "maneuver label, reason, command, compute time, the chosen candidate's cost per critic, "
             "every returned candidate's terms and total, extras")
PARAMS = Topic("/planner/params", "json", "change", "planner name, predictor and the parameters in force")
OBSERVATION = Topic("/planner/observation", "json", "tick",
                    "the planner's full input (robot, goal, tracks with history, visible cells, "
                    "laser, route); `peekpass replan` re-plans from it")
STATIC_MAP = Topic("/planner/static_map", "json", "change",
                   "the known global map the observations refer to (packed bits)")
GOVERNOR = Topic("/governor", "json", "tick",
                 "safety governor: mode, e-stop, source, restrictions, requested and sent command, "
                 "separation and visibility bounds, faults, drive state")
OPERATOR = Topic("/operator", "json", "event",
                 "operator commands: teleop, e-stop, reset, mode, missions, parameter patches, planner, sim reset")
METRICS = Topic("/metrics", "json", "tick", "the live episode metrics (sim.metrics) and the mission")
FRAME = Topic("/dashboard/frame", "json", "tick",
              "the dashboard's stream frame of the tick, byte for byte (what `peekpass replay` draws)")
GRID = Topic("/dashboard/grid", "json", "change", "the dashboard's grid message (PNG), byte for byte")

TOPICS: tuple[Topic, ...] = (SCENE, TF, LASER, COSTMAP, VISIBILITY, PLAN, PARAMS, OBSERVATION,
                             STATIC_MAP, GOVERNOR, OPERATOR, METRICS, FRAME, GRID)
#: topics with one message per control tick
TICK_TOPICS: tuple[str, ...] = tuple(t.name for t in TOPICS if t.rate == "tick")


class Channels:
    """Every recorded channel, created in one Foxglove context.

    Args:
        context: the context whose sinks (MCAP files, a WebSocket server) get the messages.
    """

    def __init__(self, context: foxglove.Context) -> None:
        self.context = context
        self.scene = SceneUpdateChannel(SCENE.name, context=context)
        self.tf = FrameTransformChannel(TF.name, context=context)
        self.laser = LaserScanChannel(LASER.name, context=context)
        self.costmap = GridChannel(COSTMAP.name, context=context)
        self.visibility = GridChannel(VISIBILITY.name, context=context)
        self.json = {t.name: foxglove.Channel(t.name, message_encoding="json", context=context)
                     for t in TOPICS if t.schema == "json"}

    def log_json(self, topic: str, message: bytes, log_time_ns: int) -> None:
        """Log an already JSON-encoded message on a JSON topic."""
        self.json[topic].log(message, log_time=log_time_ns)

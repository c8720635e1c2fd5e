"""Replayed real crowds: recorded pedestrian trajectories as the simulator's people.

SocNavBench (Biswas et al., 2021) puts the robot among real people's recorded
motion: it replays the ETH/UCY pedestrians and has the robot take the place of
one of them, from that person's start to that person's goal. This module reads
the four-column text format of those recordings (``frame ped x y``, one row per
pedestrian per annotated frame, 2.5 Hz) and replays it as a crowd:

- times come from frames: ``t = (frame - first frame) / frame step * 0.4 s``,
  the frame step being the most common gap between a person's consecutive
  frames (10 in most files, 6 in biwi_eth);
- positions are interpolated linearly between a person's annotated frames at
  any simulator time (velocities are that segment's slope); a person is
  present from their first annotated frame to their last and parked far away
  otherwise, so people appear and leave as they did in the recording;
- replayed people are bodies like any walker (sensor rays stop at them, the
  contact and personal-space measures see them) but they **do not react to
  the robot**: they walk where the recording says, through the robot if it is
  in their way. That is the protocol, not a bug; it is why a contact counts
  against the robot only when the robot drove into the person
  (``sim.metrics.AT_FAULT_MPS``).

The scene is an open plaza (``plaza_scenario``): no walls but the edges of the
map, ``PLAZA_MARGIN_M`` beyond everywhere anyone in the recording walked. The
robot's map, visibility and unseen space come from its sensors as always; in
the protocol variant ``unseen-field/1`` (``outside_field="unseen"``) the
sensors see nothing outside the recording's annotated field (``sim.field``:
the convex hull of every annotated position grown by ``FIELD_MARGIN_M``), so
that space is unseen, as the space people come from is in the real scene. With
either, the variant ``walk-in/1`` (``entry="walk-in"``, ``walk_in``) has every
replayed person walk in along their first segment before their first annotated
frame instead of appearing there; that walked-in motion is the protocol's, not
the recording's.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim.crowd import Crowd
from sim.field import AnnotatedField, annotated_field
from sim.scene import HUMAN_RADIUS_M, ReplayScene, Scenario, ScenarioError, Track
from sim.world import Hallway

#: Seconds between consecutive annotated frames of the ETH/UCY recordings (2.5 Hz).
FRAME_PERIOD_S = 0.4
#: Free space kept round everywhere anyone walked, to the map's edge [m].
PLAZA_MARGIN_M = 4.0
#: How far the annotated field reaches beyond the hull of the annotated positions [m]
#: (``unseen-field/1``; chosen on the tuning files uni_examples_train/_val among 0.5, 1.0, 1.5 and
#: 2.0 m by docs/SOCNAV.md's rule: success 0.24, 0.85, 0.92, 0.92, one at-fault contact each; the tie to the smaller).
FIELD_MARGIN_M = 1.5
#: ``outside_field`` choices: the plaza round the field is ``visible`` (and empty) or ``unseen``.
OUTSIDE_FIELD = ("visible", "unseen")
#: The protocol variant of each ``outside_field`` choice (recorded with every result).
PROTOCOL_VARIANTS = {"visible": "visible-plaza/1", "unseen": "unseen-field/1"}
#: x where a replayed person is parked while absent from the recording [m] (as ``sim.crowd``).
PARKED_X_M = -1.0e4
#: ``entry`` choices: people ``appear`` at their first annotated frame, or ``walk-in`` before it (``walk-in/1``).
ENTRIES = ("appear", "walk-in")
#: The protocol variant a walk-in adds to the plaza's (``visible-plaza/1+walk-in/1``).
WALK_IN_VARIANT = "walk-in/1"
#: Longest walk-in before a person's first annotated frame [s] (``walk-in/1``, docs/SOCNAV.md; chosen on the
#: tuning files uni_examples_train/_val among 1, 2, 4 and 8 s by its rule, peek under ``unseen-field/1`` at 1.5 m:
#: success 0.984, 0.952, 0.984, 0.984 with 1, 1, 0, 0 at-fault contacts; the tie to the shorter cap).
WALK_IN_MAX_S = 4.0
#: Below this first-segment speed a person stands at their first position during their walk-in [m/s].
WALK_IN_STANDING_MPS = 0.2
#: A walk-in starts no nearer the plaza's walls than this [m].
WALK_IN_EDGE_M = 0.5
#: Said with every ``walk-in/1`` result: the walked-in motion is the protocol's, not the recording's.
WALK_IN_NOTE = (
    "walk-in/1: before their first annotated frame each person walks in along their first segment's velocity "
    "for up to {cap:g} s (standing people stand): that motion is the protocol's, not recorded"
)


class ReplayError(ScenarioError):
    """A recording that cannot be read or replayed (names the file and line)."""


@dataclass(frozen=True, eq=False)
class Recording:
    """A whole recording file.

    Attributes:
        name: the file's stem (``biwi_eth``).
        frame_step: frame-id gap between consecutive annotated frames.
        first_frame: the smallest frame id (time 0).
        tracks: every person, in id order.
    """

    name: str
    frame_step: float
    first_frame: float
    tracks: tuple[Track, ...]

    def track(self, ped_id: int) -> Track:
        """The person with this id.

        Raises:
            KeyError: no such person.
        """
        for t in self.tracks:
            if t.ped_id == ped_id:
                return t
        raise KeyError(ped_id)

    def bounds_m(self) -> tuple[float, float, float, float]:
        """``(x_min, y_min, x_max, y_max)`` of every recorded position [m]."""
        xy = np.concatenate([t.xy_m for t in self.tracks])
        return float(xy[:, 0].min()), float(xy[:, 1].min()), float(xy[:, 0].max()), float(xy[:, 1].max())

    def field(self, margin_m: float, offset_m: tuple[float, float] = (0.0, 0.0)) -> AnnotatedField:
        """The annotated field: the hull of every recorded position, grown by ``margin_m``, shifted by ``offset_m``.

        Raises:
            ReplayError: the positions span no area.
        """
        xy = np.concatenate([t.xy_m for t in self.tracks]) + np.asarray(offset_m, dtype=float)
        try:
            return annotated_field(xy, margin_m)
        except ValueError as exc:
            raise ReplayError(f"{self.name}: {exc}") from None


def walk_in(
    track: Track,
    max_s: float,
    bounds_m: tuple[float, float, float, float],
    standing_mps: float = WALK_IN_STANDING_MPS,
) -> Track:
    """The person walked in before their first annotated frame (``walk-in/1``): one point put before it.

    They walk a straight line at their first segment's velocity that ends at
    their first position at their first time, for ``max_s`` or until its start
    would leave the rectangle ``bounds_m`` (``(x_min, y_min, x_max, y_max)``,
    in the recording's frame), whichever is shorter. A person slower than
    ``standing_mps`` on their first segment (or with one frame) stands at their
    first position for ``max_s``. The new first point is not recorded motion.

    Raises:
        ValueError: a cap that is not positive.
    """
    if not max_s > 0.0:
        raise ValueError(f"the walk-in cap must be > 0 s, got {max_s}")
    p0 = track.xy_m[0]
    v = np.zeros(2)
    if len(track.t_s) > 1:
        v = (track.xy_m[1] - p0) / (track.t_s[1] - track.t_s[0])
    duration = float(max_s)
    if float(np.hypot(*v)) < standing_mps:
        v = np.zeros(2)
    else:
        lo, hi = np.asarray(bounds_m[:2], dtype=float), np.asarray(bounds_m[2:], dtype=float)
        for a in range(2):  # the time back along -v to each side of the rectangle
            if v[a] > 0.0:
                duration = min(duration, float((p0[a] - lo[a]) / v[a]))
            elif v[a] < 0.0:
                duration = min(duration, float((hi[a] - p0[a]) / -v[a]))
        duration = max(duration, 0.0)
    if duration <= 1e-9:
        return track
    t_s = np.concatenate([[track.t_s[0] - duration], track.t_s])
    xy_m = np.concatenate([[p0 - v * duration], track.xy_m])
    return Track(track.ped_id, t_s, xy_m)


def read_recording(path: str | Path) -> Recording:
    """Read an ETH/UCY four-column file (``frame ped x y``, whitespace separated).

    Rows of one person may come in any order; a person's rows are sorted by
    frame. Blank lines are skipped.

    Raises:
        ReplayError: the file is missing, a row does not have four numbers, a
            person has the same frame twice, or the file has no rows.
    """
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ReplayError(f"cannot read {p}: {exc.strerror or exc}") from None
    rows: list[tuple[float, int, float, float]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        parts = line.split()
        if not parts:
            continue
        try:
            if len(parts) != 4:
                raise ValueError
            frame, ped, x, y = (float(v) for v in parts)
        except ValueError:
            raise ReplayError(f"{p}:{number}: expected four numbers 'frame ped x y', got {line.strip()!r}") from None
        if not all(np.isfinite((frame, ped, x, y))):
            raise ReplayError(f"{p}:{number}: not a finite number in {line.strip()!r}")
        rows.append((frame, int(round(ped)), x, y))
    if not rows:
        raise ReplayError(f"{p}: no rows")
    data = np.array([(f, i, x, y) for f, i, x, y in rows], dtype=float)
    by_ped: dict[int, np.ndarray] = {}
    for ped in sorted({r[1] for r in rows}):
        mine = data[data[:, 1] == ped]
        mine = mine[np.argsort(mine[:, 0], kind="stable")]
        if np.any(np.diff(mine[:, 0]) <= 0):
            raise ReplayError(f"{p}: pedestrian {ped} has the same frame twice")
        by_ped[ped] = mine
    gaps: Counter[float] = Counter()
    for mine in by_ped.values():
        gaps.update(np.diff(mine[:, 0]).tolist())
    step = gaps.most_common(1)[0][0] if gaps else 1.0
    first = float(data[:, 0].min())
    tracks = tuple(
        Track(ped, (mine[:, 0] - first) / step * FRAME_PERIOD_S, mine[:, 2:4].copy()) for ped, mine in by_ped.items()
    )
    return Recording(p.stem, float(step), first, tracks)


class ReplayCrowd(Crowd):
    """Recorded people as the simulator's crowd: replayed, never reacting to the robot.

    A ``sim.crowd.Crowd`` to the backend (the same arrays: ``positions_W``,
    ``velocities_W``, ``active``, ``ids``, ``radii_m``, ...), whose ``step``
    moves every person to where the recording has them at the new time and
    ignores the robot. Slots are people (``ids`` are their recording ids);
    absent people are inactive and parked at ``PARKED_X_M``.

    Args:
        hallway: the plaza.
        tracks: the people to replay.
        offset_m: added to recorded positions to give world positions [m].
        start_s: recording time at crowd time 0 [s].
        radius_m: body radius of everyone [m].
    """

    def __init__(
        self,
        hallway: Hallway,
        tracks: tuple[Track, ...],
        offset_m: tuple[float, float],
        start_s: float,
        radius_m: float = HUMAN_RADIUS_M,
    ) -> None:
        n = len(tracks)
        super().__init__(
            hallway, np.zeros((n, 2)), np.ones(n), np.zeros(n), np.zeros(n), np.full(n, radius_m),
            np.random.default_rng(0), respawn=False, kernels="numpy",
        )
        self.tracks = tracks
        self.start_s = float(start_s)
        self.ids = np.array([t.ped_id for t in tracks], dtype=np.int64)
        k = max((len(t.t_s) for t in tracks), default=1)
        # Padded per-person arrays: times beyond a person's last frame are +inf.
        self._t = np.full((n, k), np.inf)
        self._xy = np.zeros((n, k, 2))
        self._count = np.zeros(n, dtype=np.int64)
        for i, t in enumerate(tracks):
            m = len(t.t_s)
            self._t[i, :m] = t.t_s
            self._xy[i, :m] = t.xy_m + np.asarray(offset_m, dtype=float)
            self._xy[i, m:] = self._xy[i, m - 1]
            self._count[i] = m
        self._place()

    @property
    def recording_time_s(self) -> float:
        """The recording's time now [s]."""
        return self.start_s + self.time_s

    def step(
        self,
        dt_s: float,
        robot_xy_W: np.ndarray | None = None,
        robot_velocity_W: np.ndarray | None = None,
        robot_radius_m: float = 0.0,
    ) -> None:
        """Advance ``dt_s`` of recording time; the robot's arguments are ignored (people do not react)."""
        self.time_s += dt_s
        self._place()

    def _place(self) -> None:
        """Positions and velocities of everyone at the recording's time now."""
        n = len(self.tracks)
        if n == 0:
            return
        t = self.recording_time_s
        first = self._t[:, 0]
        last = self._t[np.arange(n), self._count - 1]
        eps = 1e-9
        self.active = (first <= t + eps) & (t <= last + eps)
        # Segment k..k+1 holding t (the last segment at the last frame).
        k = np.clip((self._t <= t + eps).sum(axis=1) - 1, 0, np.maximum(self._count - 2, 0))
        rows = np.arange(n)
        t0, t1 = self._t[rows, k], self._t[rows, np.minimum(k + 1, self._count - 1)]
        p0, p1 = self._xy[rows, k], self._xy[rows, np.minimum(k + 1, self._count - 1)]
        span = np.where(t1 > t0, t1 - t0, 1.0)
        w = np.clip((t - t0) / span, 0.0, 1.0)[:, None]
        pos = p0 + (p1 - p0) * w
        vel = np.where((t1 > t0)[:, None], (p1 - p0) / span[:, None], 0.0)
        self.positions_W = np.where(self.active[:, None], pos, np.array([PARKED_X_M, 0.0]))
        self.velocities_W = np.where(self.active[:, None], vel, 0.0)


def plaza_offset(recording: Recording) -> tuple[tuple[float, float], float, float]:
    """The shift from the recording's frame to the plaza's world frame, and the plaza's size.

    The plaza is the straight world of ``sim.world.Hallway`` (x from 0, y about
    0) sized to the recording's extent plus ``PLAZA_MARGIN_M`` on every side.

    Returns:
        ``((dx, dy), length_m, width_m)``: world = recorded + (dx, dy).
    """
    x0, y0, x1, y1 = recording.bounds_m()
    m = PLAZA_MARGIN_M
    length = (x1 - x0) + 2 * m
    width = (y1 - y0) + 2 * m
    return (m - x0, -0.5 * (y0 + y1)), length, width


def plaza_scenario(
    recording: Recording,
    ped_id: int,
    *,
    time_factor: float = 3.0,
    goal_tolerance_m: float = 0.5,
    outside_field: str = "visible",
    field_margin_m: float = FIELD_MARGIN_M,
    entry: str = "appear",
    walk_in_max_s: float = WALK_IN_MAX_S,
) -> Scenario:
    """The robot in place of person ``ped_id``: their start, time, heading and goal.

    The robot starts at the person's first position at their first time,
    facing their second position, and is given their last position as a goal
    (reached within ``goal_tolerance_m``); the person is left out of the
    replay; the time limit is ``time_factor`` times their tracked duration.
    With ``outside_field="unseen"`` the robot's sensors see nothing outside
    the recording's annotated field grown by ``field_margin_m`` (every
    person's positions, the replaced one's included, make the field).
    With ``entry="walk-in"`` everyone else walks in before their first
    annotated frame (``walk_in``, for at most ``walk_in_max_s``, starting no
    nearer the plaza's walls than ``WALK_IN_EDGE_M``); the replaced person
    and the field are as recorded.

    Raises:
        ReplayError: no such person, one with fewer than two frames, an
            unknown ``outside_field`` or ``entry``, a negative margin or a
            walk-in cap that is not positive (under every variant).
    """
    if outside_field not in OUTSIDE_FIELD:
        raise ReplayError(f"outside_field must be one of {', '.join(OUTSIDE_FIELD)}, got {outside_field!r}")
    if entry not in ENTRIES:
        raise ReplayError(f"entry must be one of {', '.join(ENTRIES)}, got {entry!r}")
    if not field_margin_m >= 0.0:
        raise ReplayError(f"the field margin must be >= 0 m, got {field_margin_m}")
    if not walk_in_max_s > 0.0:
        raise ReplayError(f"the walk-in cap must be > 0 s, got {walk_in_max_s}")
    try:
        me = recording.track(ped_id)
    except KeyError:
        raise ReplayError(f"{recording.name}: no pedestrian {ped_id}") from None
    if len(me.t_s) < 2:
        raise ReplayError(f"{recording.name}: pedestrian {ped_id} has one frame only")
    offset, length, width = plaza_offset(recording)
    d = np.asarray(offset)
    start = me.xy_m[0] + d
    heading = me.xy_m[1] - me.xy_m[0]
    goal = me.xy_m[-1] + d
    others = tuple(t for t in recording.tracks if t.ped_id != ped_id)
    if entry == "walk-in":
        x0, y0, x1, y1 = recording.bounds_m()
        inner = PLAZA_MARGIN_M - WALK_IN_EDGE_M
        others = tuple(walk_in(t, walk_in_max_s, (x0 - inner, y0 - inner, x1 + inner, y1 + inner)) for t in others)
    offset_W = (float(d[0]), float(d[1]))
    field = recording.field(field_margin_m, offset_W) if outside_field == "unseen" else None
    return Scenario(
        name=f"socnav-{recording.name}",
        seed=int(ped_id),
        length_m=length,
        width_m=width,
        human_speed_mps=0.0,
        density=0.0,
        crowd_humans=0,
        two_way=True,
        lanes_y_m=(),
        lane_speed_factors=(),
        lane_gain_per_m=0.0,
        placed=(),
        profile="default",
        robot_start=(float(start[0]), float(start[1]), float(np.arctan2(heading[1], heading[0]))),
        goal_xy=(float(goal[0]), float(goal[1])),
        max_time_s=round(time_factor * me.duration_s, 4),
        replay=ReplayScene(others, offset_W, me.start_s, unseen_outside=field),
        goal_tolerance_m=goal_tolerance_m,
    )


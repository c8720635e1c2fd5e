"""Read a recording back, whole, truncated or damaged, within bounds on what it may decompress.

``read_recording`` walks the file's records in order (``recording.mcap_walk``:
bounded decompression, damaged chunks skipped and counted), so it needs no
summary section: a file whose writer was killed (SIGKILL, power loss) reads
up to its last complete record, and ``Recording.truncated`` says the footer
is missing or the file ends inside a record. JSON channels decode here; the
Foxglove protobuf channels keep their bytes (``mcap-protobuf-support``
decodes them, e.g. in the tests). ``observation_from`` rebuilds the
planner's input of a tick for ``peekpass replan``.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from planner.state import GridSpec, HumanTrack, Observation, RobotState
from recording import channels as topics
from recording.convert import unpack_bits, unpack_laser
from recording.mcap_walk import MAGIC, MAX_PROBLEMS, ReadLimits, RecordingTooLarge, walk

__all__ = ["MAGIC", "ReadLimits", "Recording", "RecordingTooLarge", "is_complete", "observation_from",
           "read_recording", "static_maps"]


@dataclass
class Recording:
    """A recording's content.

    Attributes:
        path: the file.
        metadata: the ``peekpass`` metadata record (version, commit, scenario, seed, planner, params).
        schemas: topic -> schema name (``foxglove.Grid``, ... or a JSON schema id).
        messages: topic -> ``[(log_time_ns, data)]`` in file order.
        truncated: the file ends without its footer (the writer did not close it).
        error: what stopped the reading early, if anything.
        corrupt_chunks: damaged chunks skipped (their messages are missing).
        skipped_records: other records skipped as damaged (they do not parse, or a footer
            in the middle of the file).
        orphan_messages: messages of a channel the file never defined (skipped).
        data_crc_mismatch: the data section's CRC (over every record before the summary) fails.
        problems: what was wrong, one line each (the first ``MAX_PROBLEMS``).
        held_bytes: decompressed bytes of the chunks and messages read.
    """

    path: Path
    metadata: dict[str, str] = field(default_factory=dict)
    schemas: dict[str, str] = field(default_factory=dict)
    messages: dict[str, list[tuple[int, bytes]]] = field(default_factory=dict)
    truncated: bool = False
    error: str = ""
    corrupt_chunks: int = 0
    skipped_records: int = 0
    orphan_messages: int = 0
    data_crc_mismatch: bool = False
    problems: list[str] = field(default_factory=list)
    held_bytes: int = 0

    def count(self, topic: str) -> int:
        return len(self.messages.get(topic, []))

    def json(self, topic: str) -> list[Any]:
        """Every message of a JSON topic, decoded, in order.

        Raises: ValueError (or RecursionError) for a message that is not JSON.
        """
        return [json.loads(data) for _, data in self.messages.get(topic, [])]

    @property
    def ticks(self) -> int:
        """Control ticks recorded (messages on the plan channel, one per tick)."""
        return self.count(topics.PLAN.name)

    def note(self, problem: str) -> None:
        """Keep one line about damage found (the first ``MAX_PROBLEMS``)."""
        if len(self.problems) < MAX_PROBLEMS:
            self.problems.append(problem)


def is_complete(path: Path) -> bool:
    """Whether the file ends with the MCAP magic (its writer closed it); cheap, reads 8 bytes."""
    try:
        with path.open("rb") as f:
            f.seek(0, 2)
            if f.tell() < 2 * len(MAGIC):
                return False
            f.seek(-len(MAGIC), 2)
            return f.read() == MAGIC
    except OSError:
        return False


def read_recording(path: str | Path, limits: ReadLimits | None = None) -> Recording:
    """Read every message of ``path``, skipping damaged chunks.

    Args:
        path: the file.
        limits: what it may decompress (None: ``ReadLimits()``, the settings' defaults).

    Raises:
        OSError: the file cannot be opened.
        ValueError: the file is not MCAP (bad magic).
        RecordingTooLarge: (a ValueError) a chunk or the file decompresses past ``limits``.
    """
    rec = Recording(Path(path))
    with rec.path.open("rb") as f:
        size = os.fstat(f.fileno()).st_size
        if f.read(len(MAGIC)) != MAGIC:
            raise ValueError(f"{path} is not an MCAP file")
        walk(f, size, limits or ReadLimits(), rec)
    return rec


def static_maps(rec: Recording) -> dict[int, np.ndarray]:
    """The recorded static maps, by CRC."""
    out: dict[int, np.ndarray] = {}
    for m in rec.json(topics.STATIC_MAP.name):
        out[int(m["static_crc"])] = unpack_bits(m["bits"], (int(m["rows"]), int(m["cols"])))
    return out


def _opt(value: Any) -> np.ndarray | None:
    return None if value is None else np.asarray(value, dtype=float)


def observation_from(data: dict[str, Any], maps: dict[int, np.ndarray]) -> Observation:
    """The ``Observation`` a recorded ``/planner/observation`` message describes.

    Raises:
        KeyError: the file lacks the static map the observation refers to.
    """
    g = GridSpec(**data["grid"])
    return Observation(
        time_s=float(data["time_s"]),
        robot=RobotState(**data["robot"]),
        goal_W=_opt(data["goal_W"]),
        tracks=tuple(
            HumanTrack(track_id=int(t["track_id"]), position_W=np.asarray(t["position_W"], dtype=float),
                       velocity_W=np.asarray(t["velocity_W"], dtype=float),
                       history_W=np.asarray(t["history_W"], dtype=float).reshape(-1, 2),
                       history_dt_s=float(t["history_dt_s"]), radius_m=float(t["radius_m"]))
            for t in data["tracks"]),
        grid=g,
        static_occupied=maps[int(data["static_crc"])],
        visible=unpack_bits(data["visible_bits"], (g.rows, g.cols)),
        laser_W=unpack_laser(data["laser_delta"]),
        robot_radius_m=float(data["robot_radius_m"]),
        v_max_mps=float(data["v_max_mps"]),
        route_W=_opt(data["route_W"]),
    )

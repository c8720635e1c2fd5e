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

import os
from pathlib import Path
from typing import Any

import numpy as np

from planner.state import GridSpec, HumanTrack, Observation, RobotState
from recording import channels as topics
from recording.convert import unpack_bits, unpack_laser
from recording.mcap_walk import MAGIC, ReadLimits, Recording, RecordingTooLarge, walk

__all__ = ["MAGIC", "ReadLimits", "Recording", "RecordingTooLarge", "is_complete", "observation_from",
           "read_recording", "static_maps"]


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

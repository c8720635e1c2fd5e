"""rosbag2 plumbing on ``rosbags``: the typestore of a distribution and messages from plain dicts.

Messages are written as plain dicts with the ROS field names (the shape
rosbridge uses on the wire, see ``drivers.ros.messages``); ``to_ros`` turns
one into the typestore's message object, filling every field left out with
its default (zero, empty string, empty sequence, a default nested message),
so the exporter names only what it means. ``people_msgs`` (``Person``,
``People``) is not in rosbags' stores; ``typestore`` registers it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

#: ``people_msgs`` of the ROS 2 ``people`` stack (wg-perception), registered when a bag uses it
PEOPLE_MSGS: dict[str, str] = {
    "people_msgs/msg/Person": (
        "string name\n"
        "geometry_msgs/Point position\n"
        "geometry_msgs/Point velocity\n"
        "float64 reliability\n"
        "string[] tagnames\n"
        "string[] tags\n"
    ),
    "people_msgs/msg/People": "std_msgs/Header header\npeople_msgs/Person[] people\n",
}

_STORES = {"humble": Stores.ROS2_HUMBLE, "jazzy": Stores.ROS2_JAZZY}
_NUMPY = {"bool": np.bool_, "byte": np.uint8, "char": np.uint8, "int8": np.int8, "uint8": np.uint8,
          "int16": np.int16, "uint16": np.uint16, "int32": np.int32, "uint32": np.uint32,
          "int64": np.int64, "uint64": np.uint64, "float32": np.float32, "float64": np.float64}


def typestore(distro: str = "humble") -> Typestore:
    """The message definitions of ``distro`` (``humble`` or ``jazzy``) with ``people_msgs`` added.

    Raises: ValueError for another distribution.
    """
    if distro not in _STORES:
        raise ValueError(f"unknown ROS 2 distribution {distro!r}; valid: {', '.join(_STORES)}")
    store = get_typestore(_STORES[distro])
    types: dict[str, Any] = {}
    for name, text in PEOPLE_MSGS.items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


_FLOATS = {"float32", "float64"}


def _base(kind: str, data: Any) -> Any:
    """A primitive field's value (its default for None)."""
    if kind == "string":
        return "" if data is None else str(data)
    if kind == "bool":
        return bool(data)
    if kind in _FLOATS:
        return 0.0 if data is None else float(data)
    return 0 if data is None else int(data)


def _value(store: Typestore, node: tuple[Any, Any], data: Any) -> Any:
    nodetype, detail = node
    kind = int(nodetype)
    if kind == 1:  # BASE
        return _base(detail[0], data)
    if kind == 2:  # NAME: a nested message (a dict, or already one of the store's messages)
        return to_ros(store, detail, data) if data is None or isinstance(data, dict) else data
    sub, count = detail  # ARRAY (3) or SEQUENCE (4)
    items = [] if data is None else data
    if int(sub[0]) == 1 and sub[1][0] != "string":
        arr: np.ndarray = np.asarray(items, dtype=_NUMPY[sub[1][0]]).reshape(-1)
        if kind == 3 and len(arr) == 0:
            arr = np.zeros(count, dtype=_NUMPY[sub[1][0]])
        return arr
    values = [_value(store, sub, item) for item in items]
    if kind == 3 and not values:
        values = [_value(store, sub, None) for _ in range(count)]
    return values


def _fields(store: Typestore, msgtype: str) -> tuple[Any, list[tuple[str, Any]], frozenset[str]]:
    """The message class, its ``(name, node)`` fields and their names (cached per typestore)."""
    kept, cache = _CACHE.setdefault(id(store), (store, {}))
    assert kept is store  # the entry keeps its store alive, so its id is never reused
    if msgtype not in cache:
        _consts, defs = store.fielddefs[msgtype]
        cache[msgtype] = (store.types[msgtype], list(defs), frozenset(name for name, _ in defs))
    out: tuple[Any, list[tuple[str, Any]], frozenset[str]] = cache[msgtype]
    return out


_CACHE: dict[int, tuple[Typestore, dict[str, Any]]] = {}


def to_ros(store: Typestore, msgtype: str, data: dict[str, Any] | None = None) -> Any:
    """The ``msgtype`` message of ``data`` (a dict of ROS field names; missing fields default).

    A nested field may also be given as the store's message object itself (e.g. many
    ``geometry_msgs/Point`` built at once by ``points``).

    Raises: KeyError for a field name the type lacks or an unknown type.
    """
    data = {} if data is None else data
    cls, defs, names = _fields(store, msgtype)
    if not names.issuperset(data):
        raise KeyError(f"{msgtype} has no field {', '.join(sorted(set(data) - names))}")
    return cls(**{name: _value(store, node, data.get(name)) for name, node in defs})


def points(store: Typestore, xy: np.ndarray) -> list[Any]:
    """``geometry_msgs/Point`` messages (z = 0) of ``xy`` ``(K, 2)`` [m]."""
    point = store.types["geometry_msgs/msg/Point"]
    return [point(x=x, y=y, z=0.0) for x, y in np.asarray(xy, dtype=float).reshape(-1, 2).tolist()]


def header(t_ns: int, frame: str) -> dict[str, Any]:
    """A ``std_msgs/Header`` dict at ``t_ns`` [ns] in ``frame``."""
    return {"stamp": {"sec": t_ns // 1_000_000_000, "nanosec": t_ns % 1_000_000_000}, "frame_id": frame}


def yaw_quaternion(yaw: float) -> dict[str, float]:
    """A ``geometry_msgs/Quaternion`` dict for a rotation of ``yaw`` [rad] about z."""
    return {"x": 0.0, "y": 0.0, "z": float(np.sin(yaw / 2)), "w": float(np.cos(yaw / 2))}

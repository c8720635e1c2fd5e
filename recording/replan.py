"""Re-plan a recording open loop and diff it per tick (``peekpass replan FILE --planner NAME``, ``app.cli.replan``).

Each recorded ``/planner/observation`` (the planner's whole input, see
``recording.convert``) is rebuilt into an ``Observation`` and handed, in
order, to a fresh planner of the given name; its ``PlanResult`` is compared
with the recorded ``/planner/plan`` of the same tick: the maneuver label,
the command, and every cost term of the chosen candidate and its total.
Open loop: the recorded robot keeps driving as recorded, whatever the new
planner would have done. When the planner is the one recorded, the recorded
parameters (``/planner/params``, operators' live changes included) are
applied from the tick they took effect; another planner keeps its own
defaults (``blind`` is ``peek`` with c3 = 0: copying peek's c3 would hide
the difference).

Exit code 0 when no tick differs beyond ``--tolerance``, 1 when some do, so
it gates a planner change as a regression check. The laser hits are recorded to
2^-20 m (about 1 um; the planner reads them for obstacles the map lacks);
everything else round-trips exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from planner.registry import make_planner
from planner.state import Planner, PlanResult, TunablePlanner, validated_changes
from recording import channels as topics
from recording.reader import observation_from, read_recording, static_maps


@dataclass(frozen=True)
class TickDiff:
    """Where one tick's re-plan differs from the recording.

    Attributes:
        seq: the tick's sequence number; ``time_s``: its observation time [s].
        fields: names that differ (``maneuver``, ``v_mps``, ``omega_radps``, ``total``, a term name).
        recorded, replanned: ``{name: value}`` of those fields.
    """

    seq: int
    time_s: float
    fields: tuple[str, ...]
    recorded: dict[str, Any]
    replanned: dict[str, Any]


@dataclass
class ReplanReport:
    """The per-tick comparison of one recording with one planner."""

    file: str
    planner: str
    recorded_planner: str
    ticks: int = 0
    truncated: bool = False
    diffs: list[TickDiff] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        return {"file": self.file, "planner": self.planner, "recorded_planner": self.recorded_planner,
                "ticks": self.ticks, "truncated": self.truncated, "differing_ticks": len(self.diffs),
                "diffs": [d.__dict__ | {"fields": list(d.fields)} for d in self.diffs]}


def _values(plan: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {"maneuver": plan["maneuver"], "v_mps": plan["command"]["v_mps"],
                           "omega_radps": plan["command"]["omega_radps"]}
    chosen = plan.get("chosen")
    if chosen is not None:
        out["total"] = chosen["total"]
        out.update(chosen["terms"])
    return out


def _plan_values(result: PlanResult) -> dict[str, Any]:
    def f(v: float) -> float | None:
        return float(v) if math.isfinite(v) else None

    out: dict[str, Any] = {"maneuver": str(result.maneuver), "v_mps": result.command.v_mps,
                           "omega_radps": result.command.omega_radps}
    if result.chosen is not None:
        out["total"] = f(result.chosen.total)
        out.update({k: f(v) for k, v in result.chosen.terms.items()})
    return out


def _differs(a: Any, b: Any, tolerance: float) -> bool:
    if isinstance(a, int | float) and isinstance(b, int | float):
        return abs(float(a) - float(b)) > tolerance * max(1.0, abs(float(a)))
    return bool(a != b)


def _apply_params(planner: Planner, params: dict[str, Any]) -> None:
    if not isinstance(planner, TunablePlanner):
        return
    model = planner.params
    current = model.model_dump()
    changes = {k: v for k, v in params.items() if k in type(model).model_fields and current.get(k) != v}
    if changes:
        planner.set_params(validated_changes(model, changes))


def replan(path: str | Path, planner_name: str, tolerance: float = 1e-6) -> ReplanReport:
    """Re-plan every recorded tick with ``planner_name`` and collect the differences.

    Raises:
        planner.registry.UnknownPlannerError: no such planner.
        OSError, ValueError: the file cannot be read as MCAP.
    """
    rec = read_recording(path)
    maps = static_maps(rec)
    plans = {p["seq"]: p for p in rec.json(topics.PLAN.name)}
    params = sorted(rec.json(topics.PARAMS.name), key=lambda m: m["seq"])
    planner = make_planner(planner_name)
    planner.reset()
    report = ReplanReport(file=str(path), planner=planner_name, truncated=rec.truncated,
                          recorded_planner=rec.metadata.get("planner", ""))
    for data in rec.json(topics.OBSERVATION.name):
        seq = int(data["seq"])
        if seq not in plans or int(data["static_crc"]) not in maps:
            continue  # a truncated file's last tick
        while params and params[0]["seq"] <= seq:
            message = params.pop(0)
            if message["planner"] == planner_name:
                _apply_params(planner, message["params"])
        result = planner.plan(observation_from(data, maps))
        report.ticks += 1
        old, new = _values(plans[seq]), _plan_values(result)
        names = tuple(k for k in dict.fromkeys([*old, *new])
                      if _differs(old.get(k), new.get(k), tolerance))
        if names:
            report.diffs.append(TickDiff(seq=seq, time_s=float(data["time_s"]), fields=names,
                                         recorded={k: old.get(k) for k in names},
                                         replanned={k: new.get(k) for k in names}))
    return report

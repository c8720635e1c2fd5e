"""Slider ranges of the live planner parameters, read from the parameter model's JSON Schema.

The planner's own pydantic model (``PlannerParams`` for the peek-and-pass
planner of Sharma & How, "Look Before You Leap") is the one place a
parameter's bounds are written. ``GET /api/params/schema`` serves the ranges
built here, and both the dashboard page and the viser GUI build their sliders
from them, so no range is written twice and no slider clamps a value the
server holds (``nopeek`` runs with c3 = 1e4).

Rules, applied to every field generically:

- bounds are the schema's ``minimum`` / ``maximum``; an exclusive bound is
  moved in by one step;
- a missing lower bound is 0 for a non-negative default, else
  ``-10 x max(|default|, |value|, 1)``; a missing upper bound is
  ``10 x max(|default|, |value|, 1)`` (``bounded`` then says which side was
  guessed): always wide enough for the value in effect;
- a range that includes 0 and spans at least ``SYMLOG_DECADES`` decades above
  ``SYMLOG_LINEAR_M``-sized values gets a symmetric-log scale:
  ``u = sign(x) log10(1 + |x| / C)``, linear near 0, logarithmic beyond C.
"""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import BaseModel, Field

#: the parameters the dashboard and the 3D view offer as sliders, in display order
SLIDER_PARAMS: tuple[str, ...] = ("alpha_peek", "eps_peek", "alpha_coll", "c1", "c2", "c3")
#: linear threshold C of the symmetric-log scale
SYMLOG_LINEAR = 1.0
#: a range this many decades above C (and including 0) is shown on a symmetric-log scale
SYMLOG_DECADES = 2.0
#: slider positions across a range
SLIDER_STEPS = 100


class ParamRange(BaseModel):
    """One slider: where it may go and how it moves."""

    name: str
    description: str = ""
    kind: Literal["number", "integer"] = "number"
    minimum: float = Field(description="lowest value the slider offers")
    maximum: float = Field(description="highest value the slider offers")
    bounded: tuple[bool, bool] = Field(description="whether (minimum, maximum) come from the schema")
    step: float = Field(description="value step on a linear scale (integers: 1)")
    scale: Literal["linear", "symlog"] = "linear"
    linear_threshold: float = Field(default=SYMLOG_LINEAR, description="C of the symlog scale")
    default: float | None = None


class ParamsSchemaOut(BaseModel):
    """``GET /api/params/schema``: the active planner's slider ranges and its full JSON Schema."""

    planner: str
    sliders: list[ParamRange]
    json_schema: dict[str, Any]


def _nice_step(span: float) -> float:
    """1, 2 or 5 times a power of ten, near ``span / SLIDER_STEPS``."""
    raw = span / SLIDER_STEPS
    if not raw > 0 or not math.isfinite(raw):
        return 1.0
    power = 10.0 ** math.floor(math.log10(raw))
    for mult in (1.0, 2.0, 5.0, 10.0):
        if raw <= mult * power * (1 + 1e-9):
            return mult * power
    return 10.0 * power


def _numeric_property(prop: dict[str, Any]) -> dict[str, Any] | None:
    """The number/integer branch of a property (``X | None`` fields are ``anyOf``)."""
    if prop.get("type") in ("number", "integer"):
        return prop
    for branch in prop.get("anyOf", ()):
        if branch.get("type") in ("number", "integer"):
            return {**prop, **branch}
    return None


def param_range(name: str, prop: dict[str, Any], value: float | None) -> ParamRange | None:
    """The slider of one schema property, wide enough for ``value``; None for a non-number."""
    num = _numeric_property(prop)
    if num is None:
        return None
    integer = num["type"] == "integer"
    default = num.get("default")
    default_f = float(default) if isinstance(default, int | float) and not isinstance(default, bool) else None
    scale_ref = max(abs(default_f or 0.0), abs(value or 0.0), 1.0)
    lo = num.get("minimum", num.get("exclusiveMinimum"))
    hi = num.get("maximum", num.get("exclusiveMaximum"))
    bounded = (lo is not None, hi is not None)
    lo_f = float(lo) if lo is not None else (0.0 if (default_f or 0.0) >= 0.0 else -10.0 * scale_ref)
    hi_f = float(hi) if hi is not None else 10.0 * scale_ref
    if value is not None and math.isfinite(value):  # never clamp the value in effect
        lo_f, hi_f = min(lo_f, value), max(hi_f, value)
    symlog = lo_f <= 0.0 <= hi_f and max(abs(lo_f), abs(hi_f)) >= SYMLOG_LINEAR * 10.0**SYMLOG_DECADES
    step = 1.0 if integer else _nice_step(hi_f - lo_f)
    if "exclusiveMinimum" in num and lo_f == float(num["exclusiveMinimum"]):
        lo_f += step
    if "exclusiveMaximum" in num and hi_f == float(num["exclusiveMaximum"]):
        hi_f -= step
    return ParamRange(
        name=name,
        description=str(prop.get("description", "")),
        kind="integer" if integer else "number",
        minimum=lo_f,
        maximum=hi_f,
        bounded=bounded,
        step=step,
        scale="symlog" if symlog and not integer else "linear",
        default=default_f,
    )


def slider_ranges(params: BaseModel | None, names: tuple[str, ...] = SLIDER_PARAMS) -> list[ParamRange]:
    """Ranges of the sliders ``names`` that the parameter model ``params`` has, in order."""
    if params is None:
        return []
    props = type(params).model_json_schema().get("properties", {})
    values = params.model_dump()
    out = []
    for name in names:
        if name not in props:
            continue
        value = values.get(name)
        numeric = float(value) if isinstance(value, int | float) and not isinstance(value, bool) else None
        rng = param_range(name, props[name], numeric)
        if rng is not None:
            out.append(rng)
    return out


def symlog_position(value: float, threshold: float = SYMLOG_LINEAR) -> float:
    """``sign(x) log10(1 + |x| / C)``: the slider position of a value on the symlog scale."""
    return math.copysign(math.log10(1.0 + abs(value) / threshold), value)


def symlog_value(position: float, threshold: float = SYMLOG_LINEAR) -> float:
    """Inverse of ``symlog_position``."""
    return math.copysign(threshold * (10.0 ** abs(position) - 1.0), position)

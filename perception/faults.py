"""Faults of a perception stack that fails: missed detections, false positives, noise and latency.

Applied to the detections of each scan, between the detector and the tracker
(the scan itself is left whole, so the returns of a person the detector
missed still reach the planner as obstacles):

- each detection is dropped with probability ``miss_rate``;
- a Poisson number of false detections, ``false_positives_per_scan`` on average,
  appears at random free places within the scanner's range;
- every kept detection moves by Gaussian noise of ``position_noise_m`` per axis;
- the tracker sees each scan's detections ``latency_s`` late.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from perception.detect import StaticMap


@dataclass(frozen=True)
class FaultParams:
    """How the detections fail (the defaults are the evidence runs' of issue 33).

    Attributes:
        miss_rate: probability that a person's detection is dropped, in [0, 1].
        false_positives_per_scan: mean false detections per scan (Poisson).
        position_noise_m: Gaussian noise on detected positions, per axis [m].
        latency_s: delay between a scan and its detections reaching the tracker [s].
    """

    miss_rate: float = 0.1
    false_positives_per_scan: float = 0.05
    position_noise_m: float = 0.05
    latency_s: float = 0.1

    def __post_init__(self) -> None:
        if not 0.0 <= self.miss_rate <= 1.0:
            raise ValueError(f"miss_rate must be in [0, 1], got {self.miss_rate}")
        for name in ("false_positives_per_scan", "position_noise_m", "latency_s"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be >= 0, got {value}")

    @staticmethod
    def none() -> FaultParams:
        """No faults: every detection, exactly where the detector put it, at once."""
        return FaultParams(0.0, 0.0, 0.0, 0.0)


def apply_faults(
    detections_W: np.ndarray,
    sensor_W: np.ndarray,
    static_map: StaticMap,
    faults: FaultParams,
    rng: np.random.Generator,
    range_m: float,
) -> np.ndarray:
    """The detections after misses, noise and false positives (not latency).

    Args:
        detections_W: ``(D, 2 + k)``: detected body centres [m], then ``k`` columns of
            per-detection data that travel with them (false positives get the first
            row's, or zeros).
        sensor_W: ``(2,)`` [m] the scanner's position.
        static_map: where false positives may not appear (within 0.3 m of the map).
        faults: the fault rates.
        rng: the faults' random generator.
        range_m: false positives appear within this distance of the scanner [m].
    """
    dets = np.asarray(detections_W, dtype=float)
    dets = dets.reshape(-1, dets.shape[-1] if dets.ndim == 2 else 2)
    if faults.miss_rate > 0 and len(dets):
        dets = dets[rng.random(len(dets)) >= faults.miss_rate]
    if faults.position_noise_m > 0 and len(dets):
        dets = dets.copy()
        dets[:, :2] += rng.normal(0.0, faults.position_noise_m, (len(dets), 2))
    extra = int(rng.poisson(faults.false_positives_per_scan)) if faults.false_positives_per_scan > 0 else 0
    fakes = [_free_place(np.asarray(sensor_W, dtype=float), static_map, rng, range_m) for _ in range(extra)]
    found = [f for f in fakes if f is not None]
    if found:
        fakes_W = np.zeros((len(found), dets.shape[1]))
        fakes_W[:, :2] = found
        dets = np.vstack([dets, fakes_W])
    return dets


def _free_place(sensor_W: np.ndarray, static_map: StaticMap, rng: np.random.Generator, range_m: float) -> np.ndarray | None:
    """A random place within ``range_m`` of the scanner, on the map and 0.3 m from its walls (None: none found)."""
    for _ in range(20):
        r = range_m * float(np.sqrt(rng.random()))
        a = 2 * np.pi * float(rng.random())
        xy = sensor_W + r * np.array([np.cos(a), np.sin(a)])
        if bool(static_map.grid.contains(xy[None])[0]) and not bool(static_map.explains(xy[None], 0.3)[0]):
            return xy
    return None

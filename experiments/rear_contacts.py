"""``robot_rear_contacts``: contacts with humans closing in from behind that the robot brought on.

Ignoring the humans behind the robot must never be free. A *rear contact* is
a contact (surface gap below ``sim.metrics.CONTACT_GAP_M``, counted once per
human on entry) with a human whose centre is behind the robot's along the
route tangent and who moves along the route faster than the robot. It is
*robot-caused* when, within ``LOOKBACK_S`` before the contact, the robot
braked harder than ``DODGE_BRAKE_MPS2`` or moved across the route tangent
faster than ``DODGE_LATERAL_MPS`` (a dodge, the thresholds of
``experiments.panic``): it braked or swerved into the walker's way. Defined in
docs/METRICS.md; the stress arm (``rear_walkers = "blind"``, walkers who never
yield to the robot from behind) is where it counts.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from experiments.panic import DODGE_BRAKE_MPS2
from sim.backend import SimBackend
from sim.metrics import CONTACT_GAP_M, DODGE_LATERAL_MPS

#: How far back a brake or a dodge counts as the cause of a rear contact [s].
LOOKBACK_S = 1.0


class RearContactMeter:
    """Counts rear contacts and robot-caused rear contacts; call ``tick`` after every advance.

    Args:
        dt_s: control period [s].

    Attributes:
        rear_contacts: contacts with a faster human from behind.
        robot_rear_contacts: those that followed a brake or dodge of the robot.
    """

    def __init__(self, dt_s: float) -> None:
        self.dt_s = dt_s
        self.rear_contacts = 0
        self.robot_rear_contacts = 0
        self._acted: deque[bool] = deque(maxlen=max(1, int(round(LOOKBACK_S / dt_s))))
        self._prev_v: float | None = None
        self._touching: set[int] = set()

    def tick(self, backend: SimBackend) -> None:
        """Read the robot and crowd after one advance of ``backend``."""
        s = backend.robot_state
        xy = np.array([s.x_m, s.y_m])
        tangent = backend.route.locate(xy).tangent
        normal = np.array([-tangent[1], tangent[0]])
        velocity = s.v_mps * np.array([np.cos(s.theta_rad), np.sin(s.theta_rad)])
        braked = self._prev_v is not None and (self._prev_v - s.v_mps) / self.dt_s > DODGE_BRAKE_MPS2
        self._prev_v = s.v_mps
        self._acted.append(bool(braked or abs(float(velocity @ normal)) > DODGE_LATERAL_MPS))
        crowd = backend.crowd
        act = np.flatnonzero(crowd.active)
        rel = crowd.positions_W[act] - xy
        gap = np.hypot(rel[:, 0], rel[:, 1]) - crowd.radii_m[act] - backend.profile.radius_m
        touching = gap < CONTACT_GAP_M
        rear = (rel @ tangent < 0.0) & (crowd.velocities_W[act] @ tangent > float(velocity @ tangent))
        now: set[int] = set()
        for k in np.flatnonzero(touching):
            hid = int(crowd.ids[act[k]])
            now.add(hid)
            if hid in self._touching or not rear[k]:
                continue
            self.rear_contacts += 1
            if any(self._acted):
                self.robot_rear_contacts += 1
        self._touching = now

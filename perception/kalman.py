"""A constant-velocity Kalman filter in the plane (state ``x, y, vx, vy``), in numpy.

The process noise is white acceleration of standard deviation ``accel_std_mps2``
(the discretised continuous model); the measurement is the position, with
standard deviation ``measurement_std_m`` on each axis.
"""

from __future__ import annotations

import numpy as np

_H = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])


class ConstantVelocityKF:
    """One body's position and velocity estimate.

    Args:
        position_W: ``(2,)`` [m] first measured position.
        time_s: its time [s].
        accel_std_mps2: process noise, white acceleration [m/s^2].
        measurement_std_m: position measurement noise [m].
        velocity_std_mps: initial velocity uncertainty [m/s] (the velocity starts at 0).
    """

    def __init__(
        self,
        position_W: np.ndarray,
        time_s: float,
        accel_std_mps2: float = 2.0,
        measurement_std_m: float = 0.08,
        velocity_std_mps: float = 1.5,
    ) -> None:
        self.x = np.array([float(position_W[0]), float(position_W[1]), 0.0, 0.0])
        self.P = np.diag([measurement_std_m**2] * 2 + [velocity_std_mps**2] * 2)
        self.time_s = float(time_s)
        self._q = accel_std_mps2**2
        self._R = np.eye(2) * measurement_std_m**2

    @property
    def position_W(self) -> np.ndarray:
        """``(2,)`` [m] current position estimate (a copy)."""
        return self.x[:2].copy()

    @property
    def velocity_W(self) -> np.ndarray:
        """``(2,)`` [m/s] current velocity estimate (a copy)."""
        return self.x[2:].copy()

    def predicted(self, time_s: float) -> np.ndarray:
        """``(2,)`` [m] position extrapolated to ``time_s`` (the filter is unchanged)."""
        dt = float(time_s) - self.time_s
        return self.x[:2] + dt * self.x[2:]

    def predict(self, time_s: float) -> None:
        """Move the estimate forward to ``time_s`` (no-op for a time not after the current one)."""
        dt = float(time_s) - self.time_s
        if dt <= 0.0:
            return
        F = np.eye(4)
        F[0, 2] = F[1, 3] = dt
        g = np.array([0.5 * dt * dt, dt])
        q1 = self._q * np.outer(g, g)
        Q = np.zeros((4, 4))
        Q[np.ix_([0, 2], [0, 2])] = q1
        Q[np.ix_([1, 3], [1, 3])] = q1
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + Q
        self.time_s = float(time_s)

    def update(self, position_W: np.ndarray, std_m: float | None = None) -> None:
        """Fuse a measured position ``(2,)`` [m] at the current time (``std_m``: its noise, None: the filter's)."""
        z = np.asarray(position_W, dtype=float).reshape(2)
        R = self._R if std_m is None else np.eye(2) * std_m**2
        S = _H @ self.P @ _H.T + R
        K = self.P @ _H.T @ np.linalg.inv(S)
        self.x = self.x + K @ (z - _H @ self.x)
        self.P = (np.eye(4) - K @ _H) @ self.P

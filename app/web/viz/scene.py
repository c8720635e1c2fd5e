"""The viser 3D view: the same scene as the dashboard map, in 3D.

Shows what the peek-and-pass planner of Sharma & How ("Look Before You Leap:
Socially Acceptable High-Speed Ground Robot Navigation in Crowded Hallways")
sees and chooses: walls, humans, predicted samples as line segments, Psi
(hypothetical humans) as points, the costmap as a textured plane, the candidate
fan and the chosen plan. Scene nodes are created once under tree paths
(``/world/...``, ``/plan/...``) and updated through their handles inside
``server.atomic()``.

Access: viser has no access control of its own, so it listens on a Unix socket
in a private folder (``app.web.viz.unix_socket``; no TCP port) and
``app.web.viz.gate.AccessGate`` serves the configured host and port with the API's
rules (Host, Origin, token) in front of it.

Threads: the scene is updated from this module's own thread, which only reads
immutable snapshots. GUI callbacks run in viser's thread pool and call
``Runtime.update_params``, which takes the same lock as the REST routes.
"""

from __future__ import annotations

import functools
import logging
import math
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import viser

from app.runtime.loop import Runtime
from app.web.param_ranges import slider_ranges
from app.web.security import AccessPolicy
from app.web.viz.gate import AccessGate
from app.web.viz.unix_socket import private_socket_path, remove_socket_folder, viser_on_unix_socket
from planner.mapping import Costmap, StaticClearance, resample_layer
from planner.state import Observation, PlanResult
from recording.frames import planner_costmap
from recording.snapshot import Snapshot, planner_params_model

log = logging.getLogger(__name__)

#: precision of the number boxes that stand in for symmetric-log sliders
SYMLOG_BOX_STEP = 0.001
#: scene refresh rate [Hz] and costmap texture refresh period [s]
SCENE_HZ = 10.0
TEXTURE_PERIOD_S = 1.0
#: chase camera: offset behind/beside/above the robot and look-ahead [m]
CAMERA_OFFSET_M = (-7.0, -5.0, 6.0)
CAMERA_LOOK_AHEAD_M = 5.0
#: the chase camera moves once the robot has moved this far from where it looked [m]
CAMERA_STEP_M = 2.0
HUMAN_HEIGHT_M = 1.7
ROBOT_HEIGHT_M = 0.4


def _segments(paths: np.ndarray, z: float) -> np.ndarray:
    """Polylines ``(N, T, 2)`` -> line segments ``(N*(T-1), 2, 3)`` at height ``z``."""
    paths = np.asarray(paths, dtype=np.float32).reshape(-1, paths.shape[-2], 2)
    if paths.shape[1] < 2:
        return np.zeros((0, 2, 3), dtype=np.float32)
    starts, ends = paths[:, :-1], paths[:, 1:]
    seg = np.stack([starts, ends], axis=2).reshape(-1, 2, 2)
    return np.concatenate([seg, np.full(seg.shape[:2] + (1,), z, dtype=np.float32)], axis=2)


def _cost_colors(totals: np.ndarray, per: int) -> np.ndarray:
    """Green (cheap) to red (expensive), ``per`` segments per candidate -> ``(N*per, 2, 3)``."""
    t = totals - totals.min()
    t = t / t.max() if t.max() > 0 else t
    rgb = np.stack([t, 1.0 - t, np.full_like(t, 0.2)], axis=1)
    rgb = (np.repeat(rgb, per, axis=0) * 255).astype(np.uint8)
    return np.repeat(rgb[:, None, :], 2, axis=1)


class VizScene:
    """A viser server mirroring the runtime's snapshots, with risk-parameter sliders.

    Args:
        runtime: the runtime to mirror and control.
        host: public bind address of the gate (127.0.0.1 by default).
        port: public port of the gate (0: a free one, see ``port`` after ``start``).
        policy: access rules applied by the gate (default: loopback only, no token).
    """

    def __init__(self, runtime: Runtime, host: str = "127.0.0.1", port: int = 8080,
                 policy: AccessPolicy | None = None) -> None:
        self.runtime = runtime
        self.host = host
        self.port = port
        self.policy = policy if policy is not None else AccessPolicy()
        self.server: viser.ViserServer | None = None
        self.gate: AccessGate | None = None
        self.socket_path: Path | None = None
        self._sliders: dict[str, Any] = {}
        self._handles: dict[str, Any] = {}
        self._fresh = threading.Event()
        self._update_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._unsubscribe: Any = None
        self._hallway: tuple[float, float] | None = None
        self._params_version = -1
        #: per slider, the runtime's value it last showed: a sync moves a slider only when the
        #: runtime's value has moved since, so a viewer's edit still on its way is not undone
        self._shown: dict[str, float] = {}
        self._texture_s = 0.0
        self._grid_version = -1
        self._clearance = StaticClearance()
        self._camera_x: float | None = None

    # -- lifecycle ----------------------------------------------------------
    def start(self) -> None:
        self.socket_path = private_socket_path()
        with viser_on_unix_socket(self.socket_path) as internal:  # no TCP port: only the gate's
            self.server = viser.ViserServer(host=internal, port=0, verbose=False)
        try:
            self.gate = AccessGate(self.policy, self.host, self.port, str(self.socket_path)).start()
        except OSError:
            self.server.stop()
            remove_socket_folder(self.socket_path)
            raise
        self.port = self.gate.port
        obs = self.runtime.snapshot.obs
        x0 = 0.0 if obs is None else obs.robot.x_m
        dx, dy, dz = CAMERA_OFFSET_M
        self.server.initial_camera.position = (x0 + dx, dy, dz)
        self.server.initial_camera.look_at = (x0 + CAMERA_LOOK_AHEAD_M, 0.0, 0.0)
        self._build_gui()
        self._unsubscribe = self.runtime.subscribe(lambda _: self._fresh.set())
        self._thread = threading.Thread(target=self._run, name="peekpass-viser", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._fresh.set()
        if self._unsubscribe is not None:
            self._unsubscribe()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self.gate is not None:
            self.gate.stop()
        if self.server is not None:
            self.server.stop()
        if self.socket_path is not None:
            remove_socket_folder(self.socket_path)

    # -- GUI ------------------------------------------------------------------
    def _build_gui(self) -> None:
        """Sliders from the parameter model's schema (``app.web.param_ranges``), as the page builds them.

        A symmetric-log range (c2, c3: decades above 0) gets a number box, which
        viser does not quantise to a coarse linear step; every control starts at
        the value in effect, unclamped.
        """
        assert self.server is not None
        gui = self.server.gui
        folder = gui.add_folder("Risk parameters")
        with folder:
            for r in slider_ranges(planner_params_model(self.runtime.planner)):
                value = float(self.runtime.params().get(r.name, r.minimum))
                hint = r.description or None
                control: Any
                if r.scale == "symlog":
                    control = gui.add_number(r.name, value, min=r.minimum, max=r.maximum,
                                             step=SYMLOG_BOX_STEP, hint=hint)
                else:
                    control = gui.add_slider(r.name, r.minimum, r.maximum, r.step, value, hint=hint)
                control.on_update(functools.partial(self._on_slider_event, r.name))
                self._sliders[r.name] = control
                self._shown[r.name] = value
        self._follow = self.server.gui.add_checkbox("Camera follows robot", True)
        self._status = self.server.gui.add_markdown("starting")

    def _on_slider_event(self, name: str, _event: Any) -> None:
        self._on_slider(name)

    def _on_slider(self, name: str) -> None:
        """viser thread pool: push the slider value through the runtime (its lock)."""
        slider = self._sliders[name]
        current = self.runtime.params().get(name)
        if current is None or math.isclose(float(current), float(slider.value), abs_tol=1e-12):
            return
        value = float(slider.value)
        try:
            self.runtime.update_params({name: value})
        except Exception as exc:  # noqa: BLE001 - refuse the value, keep the view alive
            log.warning("viser slider %s refused: %s", name, exc)
            slider.value = float(current)
        else:
            self._shown[name] = value

    def _sync_sliders(self, snap: Snapshot) -> None:
        """Show parameter changes made elsewhere (REST, the dashboard) on the sliders.

        A slider is moved only when the runtime's value differs from the one it last showed:
        viser runs a viewer's edit on its thread pool, after it has set the slider, and a sync
        that wrote a stale snapshot's value back in between would make that edit read the old
        value and do nothing. The values are the runtime's now, not the snapshot's: a snapshot
        published before an edit was applied would write the old value back after it, and
        viser runs the slider's callback for that write too, which undid the edit.
        """
        if snap.params_version == self._params_version:
            return
        self._params_version = snap.params_version
        live = self.runtime.params()
        for name, slider in self._sliders.items():
            if name in live:
                slider.disabled = False
                value = float(live[name])
                if value > slider.max:  # never clamp the value in effect
                    slider.max = value
                if value < slider.min:
                    slider.min = value
                shown = self._shown.get(name)
                if shown is not None and math.isclose(shown, value, abs_tol=1e-12):
                    continue  # the runtime's value has not moved since this slider showed it
                self._shown[name] = value
                if not math.isclose(float(slider.value), value, abs_tol=1e-12):
                    slider.value = value
            else:
                slider.disabled = True

    # -- scene ---------------------------------------------------------------
    def _run(self) -> None:
        period = 1.0 / SCENE_HZ
        while not self._stop.is_set():
            self._fresh.wait(timeout=1.0)
            self._fresh.clear()
            if self._stop.is_set():
                break
            start = time.monotonic()
            try:
                self.update(self.runtime.snapshot)
            except Exception:  # noqa: BLE001 - the 3D view must never take the app down
                log.exception("viser scene update failed")
            self._stop.wait(max(0.0, period - (time.monotonic() - start)))

    def update(self, snap: Snapshot) -> None:
        """Mirror one snapshot into the scene (serialised: one update at a time)."""
        with self._update_lock:
            self._update(snap)

    def _update(self, snap: Snapshot) -> None:
        if self.server is None or snap.obs is None:
            return
        obs = snap.obs
        self._sync_sliders(snap)
        hallway = self.runtime.hallway()
        with self.server.atomic():
            if hallway != self._hallway:
                self._build_world(obs, hallway)
            self._update_costmap(snap, obs)
            self._update_dynamic(snap, obs)
        self._chase(obs.robot.x_m)
        m = snap.mission
        goal = "none" if m is None else f"{m.mission_id} ({m.goal_x_m:.1f}, {m.goal_y_m:.1f})"
        self._status.content = (
            f"**{snap.plan.maneuver}** · planner `{snap.planner}` · t = {obs.time_s:.1f} s  \n"
            f"v = {obs.robot.v_mps:.2f} m/s · mission {goal}"
            + ("  \n**E-STOP LATCHED**" if snap.estop else "")
        )

    def _chase(self, x_m: float) -> None:
        """Move every client's camera along with the robot, in steps (orbiting stays usable)."""
        assert self.server is not None
        if not self._follow.value:
            self._camera_x = None
            return
        if self._camera_x is not None and abs(x_m - self._camera_x) < CAMERA_STEP_M:
            return
        self._camera_x = x_m
        dx, dy, dz = CAMERA_OFFSET_M
        for client in self.server.get_clients().values():
            client.camera.position = (x_m + dx, dy, dz)
            client.camera.look_at = (x_m + CAMERA_LOOK_AHEAD_M, 0.0, 0.0)

    def _build_world(self, obs: Observation, hallway: tuple[float, float] | None) -> None:
        assert self.server is not None
        scene = self.server.scene
        self._hallway = hallway
        grid = obs.grid
        rows, cols = np.nonzero(obs.static_occupied)
        xs, ys = grid.cell_centres()
        # walls: one short box per occupied column run would be many nodes; a point
        # cloud of raised cell centres draws them at any hallway length cheaply.
        pts = np.stack([xs[cols], ys[rows], np.full(len(rows), 0.5)], axis=1).astype(np.float32)
        step = max(1, len(pts) // 20000)
        scene.add_point_cloud("/world/walls", pts[::step], (90, 96, 110),
                              point_size=grid.resolution_m * 1.5, point_shape="square")
        self._handles["robot"] = scene.add_box(
            "/world/robot", (46, 134, 222), (2 * obs.robot_radius_m, 1.6 * obs.robot_radius_m,
                                               ROBOT_HEIGHT_M))
        self._handles["robot_label"] = scene.add_label("/world/robot/label", "", position=(0, 0, 0.6))

    def _update_costmap(self, snap: Snapshot, obs: Observation) -> None:
        now = time.monotonic()
        if snap.grid_version == self._grid_version or now - self._texture_s < TEXTURE_PERIOD_S:
            return
        assert self.server is not None
        self._grid_version, self._texture_s = snap.grid_version, now
        costmap = planner_costmap(obs, snap.params, self._clearance)
        grid = costmap.grid
        width, height = grid.cols * grid.resolution_m, grid.rows * grid.resolution_m
        centre = (grid.origin_x_m + width / 2, grid.origin_y_m + height / 2, 0.0)
        # image row 0 is the top of the texture: flip so that grid row 0 sits at origin_y.
        visible = resample_layer(obs, grid, obs.visible, outside=False)
        texture = self._texture(costmap, visible)[::-1]
        handle = self._handles.get("costmap")
        if handle is None:
            self._handles["costmap"] = self.server.scene.add_image(
                "/world/costmap", texture, width, height, format="png", position=centre,
                receive_shadow=False, cast_shadow=False,
            )
        else:
            handle.image = texture
            handle.position = centre

    @staticmethod
    def _texture(costmap: Costmap, visible: np.ndarray) -> np.ndarray:
        """The planner's costmap (red where it costs), unseen cells darker, walls grey."""
        cost = np.asarray(costmap.cost, dtype=np.float32)
        rgb = np.empty(cost.shape + (3,), dtype=np.float32)
        rgb[...] = 0.91
        rgb[..., 1] -= 0.7 * cost
        rgb[..., 2] -= 0.7 * cost
        rgb[~np.asarray(visible, bool)] *= 0.55
        rgb[costmap.occupied] = (0.24, 0.25, 0.28)
        out: np.ndarray = (np.clip(rgb, 0, 1) * 255).astype(np.uint8)
        return out

    def _points(self, name: str, xy: np.ndarray, z: float, color: tuple[int, int, int],
                size: float) -> None:
        """Create once, then update: a point cloud of ``xy (N, 2)`` at height ``z``."""
        assert self.server is not None
        xy = np.asarray(xy, dtype=np.float32).reshape(-1, 2)
        visible = len(xy) > 0
        if not visible:
            xy = np.zeros((1, 2), dtype=np.float32)
        pts = np.column_stack([xy, np.full(len(xy), z, dtype=np.float32)])
        handle = self._handles.get(name)
        if handle is None:
            self._handles[name] = self.server.scene.add_point_cloud(
                name, pts, color, point_size=size, point_shape="circle", visible=visible)
        else:
            handle.points = pts
            handle.visible = visible

    def _lines(self, name: str, seg: np.ndarray, colors: Any, thickness: float) -> None:
        """Create once, then update: line segments ``(N, 2, 3)``."""
        assert self.server is not None
        visible = len(seg) > 0
        if not visible:
            seg = np.zeros((1, 2, 3), dtype=np.float32)
            colors = (0, 0, 0)
        handle = self._handles.get(name)
        if handle is None:
            self._handles[name] = self.server.scene.add_line_segments(
                name, seg, colors, thickness=thickness, visible=visible)
        else:
            handle.colors = np.broadcast_to(np.asarray(colors, dtype=np.uint8),
                                            seg.shape).copy()
            handle.points = seg
            handle.visible = visible

    def _update_dynamic(self, snap: Snapshot, obs: Observation) -> None:
        r = obs.robot
        robot = self._handles["robot"]
        robot.position = (r.x_m, r.y_m, ROBOT_HEIGHT_M / 2)
        robot.wxyz = (math.cos(r.theta_rad / 2), 0.0, 0.0, math.sin(r.theta_rad / 2))
        self._handles["robot_label"].text = str(snap.plan.maneuver)
        humans = np.array([h.position_W for h in obs.tracks], dtype=np.float32).reshape(-1, 2)
        self._points("/world/humans", humans, 0.9, (243, 156, 18), 0.5)
        truth = snap.truth.get("humans_W")
        self._points("/world/all_humans", np.zeros((0, 2)) if truth is None else truth, 0.05,
                     (250, 215, 160), 0.45)
        plan = snap.plan
        settings = self.runtime.settings
        empty = np.zeros((0, 2, 3), dtype=np.float32)
        seg = empty
        if plan.predicted_W is not None and plan.predicted_W.size:
            pred = np.asarray(plan.predicted_W)[:, : settings.stream_samples]
            seg = _segments(pred.reshape(-1, pred.shape[-2], 2), 0.05)
        self._lines("/plan/predicted", seg, (155, 89, 182), 0.02)
        psi: np.ndarray = np.zeros((0, 2))
        if plan.psi_W is not None and plan.psi_W.size:
            psi = np.asarray(plan.psi_W, dtype=np.float32)[: settings.stream_psi].reshape(-1, 2)
        self._points("/plan/psi", psi, 0.1, (22, 160, 133), 0.06)
        cands = plan.candidates[: settings.stream_candidates]
        seg, colors = empty, np.zeros((0, 2, 3), dtype=np.uint8)
        if cands:
            paths = np.stack([np.asarray(c.states)[:, :2] for c in cands])
            seg = _segments(paths, 0.08)
            colors = _cost_colors(np.array([c.total for c in cands]), paths.shape[1] - 1)
        self._lines("/plan/candidates", seg, colors, 0.02)
        seg = empty
        if plan.chosen is not None:
            seg = _segments(np.asarray(plan.chosen.states)[None, :, :2], 0.12)
        self._lines("/plan/chosen", seg, (46, 134, 222), 0.08)
        self._update_failsafe(plan)

    def _update_failsafe(self, plan: PlanResult) -> None:
        """The planner's fail-safe: the reachable front (red points) and the stored contingency
        (yellow, red while it runs)."""
        view = plan.failsafe
        front = np.zeros((0, 2)) if view is None else np.asarray(view.front_W, dtype=np.float32)
        self._points("/plan/failsafe_front", front[:: max(1, len(front) // self.runtime.settings.stream_front + 1)],
                     0.04, (231, 76, 60), 0.05)
        seg = np.zeros((0, 2, 3), dtype=np.float32)
        if view is not None and len(view.contingency_W) >= 2:
            seg = _segments(np.asarray(view.contingency_W, dtype=np.float32)[None, :, :], 0.14)
        colour = (231, 76, 60) if view is not None and view.running_contingency else (241, 196, 15)
        self._lines("/plan/failsafe_contingency", seg, colour, 0.06)

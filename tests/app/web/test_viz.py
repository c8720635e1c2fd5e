"""The viser 3D view: scene nodes follow the snapshots; sliders stay in sync with REST params."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from app.runtime.loop import Runtime
from app.web.viz.scene import VizScene
from tests.app.conftest import wait_for
from tests.app.serving import free_port


@pytest.fixture
def viz(runtime: Runtime) -> Iterator[VizScene]:
    runtime.backend.start()
    runtime.set_demo(True)
    runtime.tick()
    scene = VizScene(runtime, host="127.0.0.1", port=free_port())
    scene.start()
    yield scene
    scene.stop()
    runtime.backend.close()


def test_scene_mirrors_the_snapshot(viz: VizScene, runtime: Runtime) -> None:
    snap = runtime.tick()
    viz.update(snap)
    assert snap.obs is not None
    robot = viz._handles["robot"]
    assert tuple(robot.position)[:2] == pytest.approx((snap.obs.robot.x_m, snap.obs.robot.y_m))
    for name in ("/plan/candidates", "/plan/chosen", "/plan/psi", "/world/all_humans", "costmap"):
        assert name in viz._handles, name
    assert viz._handles["/plan/candidates"].points.shape == (3 * 10, 2, 3)
    assert viz._handles["/plan/chosen"].visible


def test_sliders_and_rest_params_stay_in_sync(viz: VizScene, runtime: Runtime) -> None:
    slider = viz._sliders["alpha_peek"]
    slider.value = 0.55
    viz._on_slider("alpha_peek")  # what viser's thread pool runs on a GUI change
    assert runtime.params()["alpha_peek"] == pytest.approx(0.55)
    runtime.update_params({"eps_peek": 0.2})
    viz.update(runtime.tick())
    assert viz._sliders["eps_peek"].value == pytest.approx(0.2)


def test_a_viewers_edit_on_its_way_survives_a_scene_update_from_before_it(viz: VizScene, runtime: Runtime) -> None:
    """viser sets a slider when a viewer's edit arrives and runs the callback later, on its thread
    pool. A scene update in between, from a snapshot taken before the edit (its parameters
    changed elsewhere, so it syncs), used to write the old value back: the callback then read it
    and the edit was lost (the viser socket test missed a slider move so, on a quiet machine)."""
    before = runtime.params()["alpha_peek"]
    runtime.update_params({"eps_peek": 0.3})  # a change made elsewhere: the next snapshot syncs
    stale = runtime.tick()
    viz._sliders["alpha_peek"].value = 0.7  # the viewer's edit has arrived; its callback has not run
    viz.update(stale)
    assert stale.params["alpha_peek"] == pytest.approx(before) != pytest.approx(0.7)
    assert viz._sliders["eps_peek"].value == pytest.approx(0.3)  # the change made elsewhere shows
    viz._on_slider("alpha_peek")
    assert runtime.params()["alpha_peek"] == pytest.approx(0.7)
    runtime.update_params({"alpha_peek": 0.25})  # and a later change elsewhere still moves the slider
    viz.update(runtime.tick())
    assert viz._sliders["alpha_peek"].value == pytest.approx(0.25)


def test_a_viewers_applied_edit_survives_a_scene_update_from_before_it(viz: VizScene, runtime: Runtime) -> None:
    """The edit's callback has run and the runtime holds the new value, but the scene's next update
    is a snapshot published before it (its parameters changed elsewhere, so it syncs). That update
    used to write the old value back on the slider, and viser ran the callback for that write
    too, which set the runtime back: the edit was lost (the viser socket test, 1 run in 8)."""
    viz._stop.set()  # the scene's own thread stops, so the test orders the updates
    viz._fresh.set()
    assert viz._thread is not None
    viz._thread.join(timeout=5.0)
    before = runtime.params()["alpha_peek"]
    runtime.update_params({"eps_peek": 0.3})  # a change made elsewhere: the next snapshot syncs
    stale = runtime.tick()
    viz._sliders["alpha_peek"].value = 0.7  # the viewer's edit arrives
    viz._on_slider("alpha_peek")  # and its callback runs
    assert runtime.params()["alpha_peek"] == pytest.approx(0.7) != pytest.approx(before)
    viz.update(stale)
    assert stale.params["alpha_peek"] == pytest.approx(before)
    assert viz._sliders["alpha_peek"].value == pytest.approx(0.7)
    assert viz._sliders["eps_peek"].value == pytest.approx(0.3)  # the change made elsewhere shows
    assert runtime.params()["alpha_peek"] == pytest.approx(0.7)


def test_scene_thread_follows_the_loop(viz: VizScene, runtime: Runtime) -> None:
    runtime.start()
    try:
        x0 = runtime.snapshot.obs.robot.x_m  # type: ignore[union-attr]
        wait_for(lambda: "robot" in viz._handles and viz._handles["robot"].position[0] > x0 + 0.05)
    finally:
        runtime._stop.set()
        if runtime._thread is not None:
            runtime._thread.join()


def test_viser_controls_come_from_the_schema_and_hold_nopeeks_c3() -> None:
    from planner.config import NOPEEK_C3
    from tests.app.conftest import fast_settings
    from tests.app.fakes import HallwayBackend

    runtime = Runtime(fast_settings(planner="nopeek"), backend=HallwayBackend())
    scene = VizScene(runtime, host="127.0.0.1", port=free_port())
    scene.start()
    try:
        assert set(scene._sliders) == {"alpha_peek", "eps_peek", "alpha_coll", "c1", "c2", "c3"}
        c3 = scene._sliders["c3"]
        assert c3.value == NOPEEK_C3 and c3.max >= NOPEEK_C3
        scene._on_slider("alpha_peek")  # an untouched control sends nothing
        assert runtime.params()["c3"] == NOPEEK_C3
        c3.max = 100.0  # a control narrower than the value in effect is widened, not clamped
        scene._params_version = -1
        scene.update(runtime.tick())
        assert c3.max >= NOPEEK_C3 and c3.value == NOPEEK_C3
    finally:
        scene.stop()


def test_scene_draws_the_failsafe_front_and_contingency(viz: VizScene, runtime: Runtime) -> None:
    """The fake planner's fail-safe view: a 6-point contingency (5 segments) and a 5-cell front."""
    viz.update(runtime.tick())
    contingency = viz._handles["/plan/failsafe_contingency"]
    assert contingency.visible and contingency.points.shape == (5, 2, 3)
    front = viz._handles["/plan/failsafe_front"]
    assert front.visible and front.points.shape == (5, 3)

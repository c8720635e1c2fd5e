"""``peekpass run --record``: every tick of a headless episode, read back with the mcap libraries."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from experiments.episode import run_episode
from recording import channels as topics
from recording.episode import EpisodeRecorder
from recording.reader import read_recording
from tests.recording.helpers import decode_all


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, EpisodeRecorder, int]:
    path = tmp_path_factory.mktemp("rec") / "episode.mcap"
    hook = EpisodeRecorder(path, keep=True)
    try:
        result = run_episode("hallway-25", "peek", seed=3, max_time_s=2.0, on_tick=hook)
    finally:
        hook.close()
    return path, hook, int(result.metrics["ticks"])


def test_every_channel_decodes_and_tick_channels_have_one_message_per_tick(recorded) -> None:
    path, hook, ticks = recorded
    rec = read_recording(path)
    assert not rec.truncated and rec.error == ""
    assert ticks == 20 and len(hook.snapshots) == ticks
    decoded = decode_all(rec)
    expected = {t.name for t in topics.TOPICS} - {topics.OPERATOR.name}  # no operator in a headless run
    assert set(decoded) == expected
    for name in topics.TICK_TOPICS:
        assert len(decoded[name]) == ticks, name
    for name in (topics.STATIC_MAP.name, topics.PARAMS.name, topics.COSTMAP.name):
        assert len(decoded[name]) == 1, name  # once: nothing changed
    assert 1 <= len(decoded[topics.VISIBILITY.name]) <= ticks
    assert rec.schemas[topics.SCENE.name] == "foxglove.SceneUpdate"
    assert rec.schemas[topics.COSTMAP.name] == "foxglove.Grid"


def test_pose_and_human_count_at_each_tick_equal_the_snapshot(recorded) -> None:
    path, hook, _ = recorded
    decoded = decode_all(read_recording(path))
    assert any(snap.obs.tracks for snap in hook.snapshots)  # the comparison sees humans
    for snap, tf, scene, plan in zip(hook.snapshots, decoded[topics.TF.name], decoded[topics.SCENE.name],
                                     decoded[topics.PLAN.name], strict=True):
        r = snap.obs.robot
        assert (tf.translation.x, tf.translation.y) == (r.x_m, r.y_m)
        assert math.isclose(2 * math.atan2(tf.rotation.z, tf.rotation.w), r.theta_rad, abs_tol=1e-9)
        entities = {e.id: e for e in scene.entities}
        assert len(entities["humans"].cylinders) == len(snap.obs.tracks)
        assert len(entities["truth"].cylinders) == len(snap.truth["humans_W"])
        assert plan["seq"] == snap.seq and plan["maneuver"] == str(snap.plan.maneuver)


def test_file_metadata_names_the_run(recorded) -> None:
    path, _, _ = recorded
    meta = read_recording(path).metadata
    assert (meta["scenario"], meta["seed"], meta["planner"], meta["source"]) == ("hallway-25", "3", "peek", "run")
    assert json.loads(meta["params"])["alpha_peek"] > 0
    assert meta["commit"] and meta["version"]


def test_the_governor_channel_carries_each_ticks_sent_command(recorded) -> None:
    """The shipped stack's governor decides what is sent: the recording says what and why."""
    path, hook, ticks = recorded
    governor = decode_all(read_recording(path))[topics.GOVERNOR.name]
    assert len(governor) == ticks
    for snap, message in zip(hook.snapshots, governor, strict=True):
        assert snap.decision is not None
        assert message["seq"] == snap.seq and message["source"] == str(snap.decision.source)
        assert message["command"] == {"v_mps": snap.decision.command.v_mps,
                                      "omega_radps": snap.decision.command.omega_radps}
        assert "failsafe_v_bound_mps" in message

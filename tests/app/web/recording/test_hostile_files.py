"""Hostile and damaged recordings: a zstd bomb, bit flips, malformed and deeply nested messages (issue 29).

Every file is generated here. ``peekpass replay --check FILE`` reads a file
the way ``peekpass replay`` does before it serves: it must refuse a bomb in
one line (exit 2) with its peak memory far below what the bomb inflates to,
and open a damaged file with what it can, counting what it skipped, never
with a traceback. The replay routes answer the same files with a 4xx or the
readable ticks.
"""

from __future__ import annotations

import json
import os
import random
import struct
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import pytest
import zstandard
from fastapi.testclient import TestClient
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, DataEnd, Footer, Header
from mcap.writer import Writer

from app.cli import main
from app.web.replay import FILE_ID, ReplayIndex, create_replay_app
from experiments.episode import run_episode
from recording import channels as topics
from recording.episode import EpisodeRecorder
from recording.reader import MAGIC, ReadLimits, read_recording

REPO = Path(__file__).resolve().parents[4]
#: what the bomb inflates to [bytes]
BOMB_BYTES = 2_000_000_000
#: the issue's bound on the replay process's peak memory [bytes]
PEAK_RSS_MAX = 600 * 2**20
#: bit-flip files per part of the file
FLIPS_PER_PART = 3

Edit = Callable[[str, int, bytes], bytes | None]


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real 30-tick recording, one chunk per tick."""
    path = tmp_path_factory.mktemp("hostile") / "run.mcap"
    hook = EpisodeRecorder(path)
    hook.recorder.flush_period_s = 0.0
    try:
        run_episode("hallway-25", "peek", seed=5, max_time_s=3.0, on_tick=hook)
    finally:
        hook.close()
    return path


#: Runs ``peekpass replay --check`` and writes the child's own peak RSS (``VmHWM`` of its own
#: address space) to the file named by ``PEAK_FILE``. ``ru_maxrss`` from ``wait4`` would not do:
#: Linux folds the parent's resident size at fork into the child's, so a child of a large pytest
#: process reports the parent's size whatever it did itself.
_MEASURED = """
import os, sys
from app.cli import main
try:
    code = main(["replay", "--check", sys.argv[1]])
finally:
    with open("/proc/self/status") as status, open(os.environ["PEAK_FILE"], "w") as out:
        out.write(next(line for line in status if line.startswith("VmHWM:")).split()[1])
sys.exit(code)
"""


def check(path: Path, env: dict[str, str] | None = None) -> tuple[int, str, str, int]:
    """``peekpass replay --check path`` in a child: exit code, stdout, stderr, the child's peak RSS [bytes]."""
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err, \
            tempfile.NamedTemporaryFile("r") as peak:
        proc = subprocess.Popen([sys.executable, "-c", _MEASURED, str(path)], cwd=REPO, stdout=out, stderr=err,
                                env={**os.environ, "PYTHONPATH": str(REPO), "PEAK_FILE": peak.name, **(env or {})})
        try:
            proc.wait(timeout=300.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        out.seek(0)
        err.seek(0)
        return proc.returncode, out.read(), err.read(), int(peak.read() or 0) * 1024  # VmHWM is in kB


def _records(*records: object) -> bytes:
    builder = RecordBuilder()
    for r in records:
        r.write(builder)  # type: ignore[attr-defined]
    return MAGIC + builder.end() + MAGIC


def _bomb(declared: int) -> bytes:
    """One chunk whose zstd payload (about 60 KB) inflates to ``BOMB_BYTES``; it declares ``declared``."""
    obj = zstandard.ZstdCompressor(level=1).compressobj(size=BOMB_BYTES)
    piece = bytes(16 * 2**20)
    parts, left = [], BOMB_BYTES
    while left:
        n = min(left, len(piece))
        parts.append(obj.compress(piece if n == len(piece) else piece[:n]))
        left -= n
    parts.append(obj.flush())
    payload = b"".join(parts)
    assert len(payload) < 100_000
    return _records(
        Header(profile="", library="hostile"),
        Channel(id=1, topic=topics.FRAME.name, message_encoding="json", schema_id=0, metadata={}),
        Chunk(compression="zstd", data=payload, message_start_time=0, message_end_time=0,
              uncompressed_crc=0, uncompressed_size=declared),
        DataEnd(data_section_crc=0), Footer(summary_start=0, summary_offset_start=0, summary_crc=0))


@pytest.mark.parametrize("declared", [BOMB_BYTES, 4096], ids=["declared", "lying"])
def test_a_zstd_bomb_is_refused_in_one_line_with_bounded_memory(tmp_path: Path, declared: int) -> None:
    bomb = tmp_path / "bomb.mcap"
    bomb.write_bytes(_bomb(declared))
    code, out, err, peak = check(bomb)
    assert code == 2, (out, err)
    assert "Traceback" not in err and out == ""
    (line,) = err.strip().splitlines()
    assert "PEEKPASS_REPLAY_MAX_CHUNK_MB" in line and "refused" in line and "bomb.mcap" in line
    assert peak < PEAK_RSS_MAX, f"peak RSS {peak / 2**20:.0f} MiB"


def test_the_chunk_limit_is_a_setting(tmp_path: Path, recording: Path) -> None:
    biggest = max(len(d) for msgs in read_recording(recording).messages.values() for _, d in msgs)
    assert biggest > 10_000
    with pytest.raises(ValueError, match="PEEKPASS_REPLAY_MAX_CHUNK_MB"):
        read_recording(recording, ReadLimits(chunk_bytes=biggest // 2))
    with pytest.raises(ValueError, match="PEEKPASS_REPLAY_MAX_FILE_MB"):
        read_recording(recording, ReadLimits(file_bytes=biggest * 3))
    code, _, err, _ = check(recording, {"PEEKPASS_REPLAY_MAX_CHUNK_MB": "1"})
    assert code == 0, err  # a real tick's chunk is far below 1 MB
    code, _, err, _ = check(recording, {"PEEKPASS_REPLAY_MAX_FILE_MB": "1"})
    assert code == 2 and "PEEKPASS_REPLAY_MAX_FILE_MB" in err and len(err.strip().splitlines()) == 1


def test_the_replay_routes_answer_a_bomb_with_a_4xx(tmp_path: Path) -> None:
    bomb = tmp_path / "bomb.mcap"
    bomb.write_bytes(_bomb(4096))
    with TestClient(create_replay_app(bomb)) as client:
        answer = client.get(f"/api/replay/{FILE_ID}")
        assert answer.status_code == 422
        assert "PEEKPASS_REPLAY_MAX_CHUNK_MB" in answer.json()["detail"]
        assert client.get(f"/api/replay/{FILE_ID}/ticks/0").status_code == 422


def _layout(data: bytes) -> list[tuple[int, int, int]]:
    """(start, end, opcode) of each top-level record of a well-formed file."""
    out, pos = [], len(MAGIC)
    while pos < len(data) - len(MAGIC):
        opcode, length = struct.unpack_from("<BQ", data, pos)
        out.append((pos, pos + 9 + length, opcode))
        pos += 9 + length
    return out


def _regions(data: bytes) -> dict[str, list[tuple[int, int]]]:
    """Byte ranges of the file's parts, by name (a flip is placed in one of a part's ranges)."""
    layout = _layout(data)
    data_end = next(start for start, _, op in layout if op == Opcode.DATA_END)
    footer = next(start for start, _, op in layout if op == Opcode.FOOTER)
    section = [r for r in layout if r[0] < data_end]
    chunks = [(s, e) for s, e, op in section if op == Opcode.CHUNK]
    return {
        "magic": [(0, len(MAGIC))],
        "chunk payload": [(s + 9 + 40, e) for s, e in chunks],
        "chunk header": [(s + 9, s + 9 + 40) for s, _ in chunks],  # times, sizes, CRC, compression, length
        "record opcode": [(s, s + 1) for s, _, _ in section],
        "record length": [(s + 1, s + 9) for s, _, _ in section],
        "header and metadata": [(s, e) for s, e, op in section if op in (Opcode.HEADER, Opcode.METADATA)],
        "data end": [(data_end, data_end + 13)],
        "summary": [(data_end + 13, footer)],
        "footer and magic": [(footer, len(data))],
    }


#: the flips: (part of the file, seed)
FLIPS = [(part, seed) for part in ("magic", "chunk payload", "chunk header", "record opcode", "record length",
                                   "header and metadata", "data end", "summary", "footer and magic")
         for seed in range(FLIPS_PER_PART)]


@pytest.mark.parametrize(("part", "seed"), FLIPS, ids=[f"{p.replace(' ', '-')}-{s}" for p, s in FLIPS])
def test_a_bit_flip_anywhere_opens_what_it_can_or_exits_2_in_one_line(
        tmp_path: Path, recording: Path, capsys: pytest.CaptureFixture[str], part: str, seed: int) -> None:
    original = recording.read_bytes()
    rng = random.Random(f"{part}-{seed}")
    lo, hi = rng.choice(_regions(original)[part])
    offset = rng.randrange(lo, hi)
    data = bytearray(original)
    data[offset] ^= 1 << rng.randrange(8)
    flipped = tmp_path / "flipped.mcap"
    flipped.write_bytes(bytes(data))
    code = main(["replay", "--check", str(flipped)])  # any exception fails the test: no traceback
    out, err = capsys.readouterr()
    lines = (out + err).strip().splitlines()
    assert len(lines) == 1, lines
    if part == "magic":
        assert code == 2 and "not an MCAP file" in err
        return
    assert code == 0, err
    index = ReplayIndex.load(flipped)
    assert 0 <= index.ticks <= 30 and lines[0] == f"peekpass replay: {flipped}: {index.describe()}"
    if part not in ("summary", "footer and magic"):  # the data section: the damage is found and said
        assert index.damaged or index.rec.truncated, (offset, lines)
        assert any(w in lines[0] for w in ("skipped", "CRC mismatch", "truncated", "damaged")), (offset, lines)
    else:  # every message is there
        assert index.ticks == 30 and not index.rec.truncated
    with TestClient(create_replay_app(flipped)) as client:
        summary = client.get(f"/api/replay/{FILE_ID}").json()
        assert summary["ticks"] == index.ticks and summary["damage"]["summary"] == index.describe()
        for i in range(index.ticks):
            tick = client.get(f"/api/replay/{FILE_ID}/ticks/{i}")
            assert tick.status_code == 200 and json.loads(tick.content)["frame"]["type"] == "frame"


def test_many_flips_in_every_chunk_still_open(tmp_path: Path, recording: Path) -> None:
    data = bytearray(recording.read_bytes())
    chunks = [(s, e) for s, e, op in _layout(bytes(data)) if op == 0x06]
    rng = random.Random(99)
    for start, end in chunks[::3]:  # a payload byte of every third chunk
        data[rng.randrange(start + 60, end)] ^= 0x10
    flipped = tmp_path / "flips.mcap"
    flipped.write_bytes(bytes(data))
    code, out, err, _ = check(flipped)
    assert code == 0 and "Traceback" not in err
    index = ReplayIndex.load(flipped)
    assert index.rec.corrupt_chunks == len(chunks[::3]) == 10
    assert index.ticks == 20
    assert out.strip() == f"peekpass replay: {flipped}: {index.describe()}"
    assert "10 damaged chunks skipped" in out


def rewrite(src: Path, dst: Path, edit: Edit) -> None:
    """Copy ``src`` to ``dst`` through the mcap writer, ``edit(topic, n, data)`` choosing each message's
    data (``n``: its index on its topic; None drops it)."""
    seen: dict[str, int] = {}
    with src.open("rb") as f, dst.open("wb") as out:
        writer = Writer(out)
        writer.start()
        schemas: dict[int, int] = {}
        chans: dict[int, int] = {}
        for schema, channel, message in make_reader(f).iter_messages():
            if schema is not None and schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in chans:
                chans[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, schemas.get(channel.schema_id, 0))
            n = seen.get(channel.topic, 0)
            seen[channel.topic] = n + 1
            data = edit(channel.topic, n, message.data)
            if data is not None:
                writer.add_message(chans[channel.id], message.log_time, data, message.publish_time)
        writer.finish()


def _deep(depth: int) -> bytes:
    return b"[" * depth + b"]" * depth


def _without_maneuver(data: bytes) -> bytes:
    plan = json.loads(data)
    del plan["maneuver"]
    return json.dumps(plan).encode()


@pytest.mark.parametrize(("what", "edit"), [
    ("plan without maneuver",
     lambda topic, n, data: _without_maneuver(data) if topic == topics.PLAN.name and n == 5 else data),
    ("plan nested 200 000 deep",
     lambda topic, n, data: _deep(200_000) if topic == topics.PLAN.name and n == 5 else data),
    ("metrics nested 200 000 deep",
     lambda topic, n, data: _deep(200_000) if topic == topics.METRICS.name and n == 5 else data),
    ("first frame nested 200 000 deep",
     lambda topic, n, data: _deep(200_000) if topic == topics.FRAME.name and n == 0 else data),
    ("frame not JSON",
     lambda topic, n, data: data[: len(data) // 2] if topic == topics.FRAME.name and n == 5 else data),
])
def test_a_malformed_message_skips_its_tick_and_is_counted(tmp_path: Path, recording: Path, what: str,
                                                           edit: Edit) -> None:
    bad = tmp_path / "bad.mcap"
    rewrite(recording, bad, edit)
    code, out, err, _ = check(bad)
    assert code == 0 and "Traceback" not in err, err
    assert out.strip().endswith("29 ticks, complete, 1 malformed message skipped"), (what, out)
    index = ReplayIndex.load(bad)
    assert index.ticks == 29 and index.malformed == 1 and index.incomplete == 0
    with TestClient(create_replay_app(bad)) as client:
        summary = client.get(f"/api/replay/{FILE_ID}").json()
        assert summary["ticks"] == 29 and summary["damage"]["malformed_messages"] == 1
        assert len(summary["maneuvers"]) == 29
        for i in range(29):
            assert client.get(f"/api/replay/{FILE_ID}/ticks/{i}").status_code == 200


def test_a_clean_recording_reports_nothing_skipped(recording: Path) -> None:
    code, out, err, _ = check(recording)
    assert code == 0 and err == "" and out.strip().endswith(": 30 ticks, complete")
    index = ReplayIndex.load(recording)
    assert not index.damaged and index.incomplete == 0 and index.malformed == 0


def test_a_tuning_recording_is_reused_only_when_it_reads_whole(tmp_path: Path, recording: Path) -> None:
    from app.web.tuning_recordings import _reusable_ticks

    assert _reusable_ticks(recording) == 30
    bomb = tmp_path / "bomb.mcap"
    bomb.write_bytes(_bomb(4096))
    assert _reusable_ticks(bomb) is None  # recorded again, not a 500
    data = bytearray(recording.read_bytes())
    start, end, _ = next(r for r in _layout(bytes(data)) if r[2] == Opcode.CHUNK)
    data[end - 10] ^= 0x01
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(data))
    assert _reusable_ticks(damaged) is None and _reusable_ticks(tmp_path / "none.mcap") is None

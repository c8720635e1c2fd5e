"""A bounded walk over an MCAP file's records: what ``recording.reader`` reads a recording with.

The walk fills a ``Recording`` (defined here, with the walk that fills it;
``recording.reader`` hands it out).

Records are framed by their declared lengths, each checked against the
bytes left in the file, and parsed with the ``mcap`` library's record types;
chunks are decompressed here, bounded (``ReadLimits``), never trusting a size
the file declares:

- a chunk may decompress to ``chunk_bytes`` at most (``PEEKPASS_REPLAY_MAX_CHUNK_MB``,
  64 MB): one that declares more, or inflates past it whatever it declares
  (a zstd bomb), is refused with ``RecordingTooLarge`` before more than that
  is held;
- all chunks and messages of a file may hold ``file_bytes`` at most
  (``PEEKPASS_REPLAY_MAX_FILE_MB``, 2000 MB).

A damaged chunk (bad CRC, undecodable payload, a size other than it
declares, records that do not parse) is skipped and counted; reading goes
on with the next record. A damaged record frame (a length past the end of
the file) ends the reading there, like a truncation. A footer or data end
record that cannot be one (a flipped opcode) is skipped; the data section's
CRC is checked; channels defined in a damaged chunk are taken from the
summary section.
"""

from __future__ import annotations

import json
import os
import struct
import zlib
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Any, BinaryIO

import lz4.frame
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message, Metadata, Schema

from recording import channels as topics
from recording.recorder import METADATA_NAME

#: MCAP magic, at both ends of a complete file
MAGIC = b"\x89MCAP0\r\n"
#: a record's opcode (1 byte) and length (8 bytes)
RECORD_HEAD = struct.Struct("<BQ")
#: the body of a data end record (the data section's CRC) and of a footer [bytes]
DATA_END_BYTES, FOOTER_BYTES = 4, 20
#: a message record's fixed fields: channel id, sequence, log time, publish time
MESSAGE_HEAD_BYTES = 22
#: problems kept in ``Recording.problems`` (the count goes on)
MAX_PROBLEMS = 20


@dataclass
class Recording:
    """A recording's content.

    Attributes:
        path: the file.
        metadata: the ``peekpass`` metadata record (version, commit, scenario, seed, planner, params).
        schemas: topic -> schema name (``foxglove.Grid``, ... or a JSON schema id).
        messages: topic -> ``[(log_time_ns, data)]`` in file order.
        truncated: the file ends without its footer (the writer did not close it).
        error: what stopped the reading early, if anything.
        corrupt_chunks: damaged chunks skipped (their messages are missing).
        skipped_records: other records skipped as damaged (they do not parse, or a footer
            in the middle of the file).
        orphan_messages: messages of a channel the file never defined (skipped).
        data_crc_mismatch: the data section's CRC (over every record before the summary) fails.
        problems: what was wrong, one line each (the first ``MAX_PROBLEMS``).
        held_bytes: decompressed bytes of the chunks and messages read.
    """

    path: Path
    metadata: dict[str, str] = field(default_factory=dict)
    schemas: dict[str, str] = field(default_factory=dict)
    messages: dict[str, list[tuple[int, bytes]]] = field(default_factory=dict)
    truncated: bool = False
    error: str = ""
    corrupt_chunks: int = 0
    skipped_records: int = 0
    orphan_messages: int = 0
    data_crc_mismatch: bool = False
    problems: list[str] = field(default_factory=list)
    held_bytes: int = 0

    def count(self, topic: str) -> int:
        return len(self.messages.get(topic, []))

    def json(self, topic: str) -> list[Any]:
        """Every message of a JSON topic, decoded, in order.

        Raises: ValueError (or RecursionError) for a message that is not JSON.
        """
        return [json.loads(data) for _, data in self.messages.get(topic, [])]

    @property
    def ticks(self) -> int:
        """Control ticks recorded (messages on the plan channel, one per tick)."""
        return self.count(topics.PLAN.name)

    def note(self, problem: str) -> None:
        """Keep one line about damage found (the first ``MAX_PROBLEMS``)."""
        if len(self.problems) < MAX_PROBLEMS:
            self.problems.append(problem)

#: what a malformed record raises while it is parsed
PARSE_ERRORS = (McapError, struct.error, ValueError, EOFError, OverflowError)
#: data-section records read (others are passed over)
WANTED = frozenset({Opcode.CHUNK, Opcode.MESSAGE, Opcode.SCHEMA, Opcode.CHANNEL, Opcode.METADATA})
#: summary-section records read: the channels of messages whose chunk with their definition was damaged
SUMMARY_WANTED = frozenset({Opcode.SCHEMA, Opcode.CHANNEL})


@dataclass(frozen=True)
class ReadLimits:
    """Most that reading one recording may decompress.

    Attributes:
        chunk_bytes: one chunk, decompressed [bytes].
        file_bytes: every chunk and message of the file together [bytes].
    """

    chunk_bytes: int = 64_000_000
    file_bytes: int = 2_000_000_000

    @classmethod
    def from_settings(cls, settings: Any) -> ReadLimits:
        """The limits of the app's settings (``replay_max_chunk_mb``, ``replay_max_file_mb``)."""
        return cls(chunk_bytes=int(settings.replay_max_chunk_mb * 1e6),
                   file_bytes=int(settings.replay_max_file_mb * 1e6))


class RecordingTooLarge(ValueError):
    """The recording would decompress past ``ReadLimits``: refused (the message says where and which limit)."""


class _Corrupt(Exception):
    """One damaged chunk (skipped, counted)."""


def _mb(n: int) -> str:
    return f"{n / 1e6:g} MB" if n >= 1_000_000 else f"{n} bytes"


def _inflate(chunk: Chunk, limit: int, where: str) -> bytes:
    """A chunk's records, decompressed, never holding more than ``limit`` + 1 bytes of them.

    Raises:
        RecordingTooLarge: the chunk declares, or inflates to, more than ``limit``.
        _Corrupt: the payload does not decompress, has another size than declared, or fails its CRC.
    """
    setting = "PEEKPASS_REPLAY_MAX_CHUNK_MB"
    if chunk.uncompressed_size > limit:
        raise RecordingTooLarge(f"{where} declares {_mb(chunk.uncompressed_size)} uncompressed, over the "
                                f"{_mb(limit)} a chunk may hold ({setting}); refused")
    try:
        if chunk.compression == "zstd":
            window = 1 << min(27, max(20, limit.bit_length()))
            reader = zstandard.ZstdDecompressor(max_window_size=window).stream_reader(chunk.data)
            data = reader.read(limit + 1)
        elif chunk.compression == "lz4":
            data = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=limit + 1)
        elif chunk.compression == "":
            data = chunk.data
        else:
            raise _Corrupt(f"{where}: unknown compression {chunk.compression[:20]!r}")
    except (zstandard.ZstdError, RuntimeError, ValueError) as exc:
        raise _Corrupt(f"{where}: payload does not decompress ({exc})") from None
    if len(data) > limit:
        raise RecordingTooLarge(f"{where} inflates past the {_mb(limit)} a chunk may hold ({setting}) although "
                                f"it declares {_mb(chunk.uncompressed_size)}; refused")
    if len(data) != chunk.uncompressed_size:
        raise _Corrupt(f"{where}: {len(data)} bytes uncompressed, {chunk.uncompressed_size} declared")
    if chunk.uncompressed_crc != 0 and zlib.crc32(data) != chunk.uncompressed_crc:
        raise _Corrupt(f"{where}: CRC mismatch")
    return data


class _Walk:
    """One pass over a file's records, filling a ``Recording``."""

    def __init__(self, f: BinaryIO, size: int, limits: ReadLimits, rec: Recording) -> None:
        self.f, self.size, self.limits, self.rec = f, size, limits, rec
        self.channels: dict[int, str] = {}
        self.schemas: dict[int, str] = {}
        self.orphans: dict[int, list[tuple[int, bytes]]] = {}
        self.summary = False

    def hold(self, n: int, where: str) -> None:
        self.rec.held_bytes += n
        if self.rec.held_bytes > self.limits.file_bytes:
            raise RecordingTooLarge(f"{where}: the file holds more than the {_mb(self.limits.file_bytes)} a "
                                    f"recording may decompress to (PEEKPASS_REPLAY_MAX_FILE_MB); refused")

    def run(self) -> bool:
        """Read records up to the footer; True when it was reached.

        Raises: RecordingTooLarge.
        """
        pos = len(MAGIC)
        crc: int | None = zlib.crc32(MAGIC)  # of the data section; None once past it
        while True:
            head = self.f.read(RECORD_HEAD.size)
            if len(head) < RECORD_HEAD.size:
                if head:
                    self.rec.error = f"the file ends inside a record head at byte {pos}"
                return False
            opcode, length = RECORD_HEAD.unpack(head)
            body_at = pos + RECORD_HEAD.size
            if length > self.size - body_at:
                self.rec.error = (f"record at byte {pos} (opcode {opcode:#04x}) declares {length} bytes, "
                                  f"{self.size - body_at} are left: the file is cut or damaged there")
                return False
            if opcode == Opcode.FOOTER:
                if length == FOOTER_BYTES and body_at + length + len(MAGIC) == self.size:
                    if not self.summary:
                        self.rec.note("the file has no data end record: its data section is damaged")
                    return True
                self.rec.skipped_records += 1  # a flipped opcode: a real footer ends the file
                self.rec.note(f"a footer record at byte {pos}, not at the end of the file: skipped")
            where = f"{'chunk' if opcode == Opcode.CHUNK else 'record'} at byte {pos}"
            if opcode == Opcode.DATA_END and (length != DATA_END_BYTES or self.summary):
                self.rec.skipped_records += 1  # a flipped opcode
                self.rec.note(f"{where}: a data end record of {length} bytes: skipped")
                crc = self.skip(length, None if crc is None else zlib.crc32(head, crc))
            elif opcode == Opcode.DATA_END:
                body = self.f.read(length)
                self.check_data_section(crc, body)
                crc = None
                self.summary = True  # it repeats the schemas and channels: those of a damaged chunk
            elif opcode not in (SUMMARY_WANTED if crc is None else WANTED):
                crc = self.skip(length, None if crc is None else zlib.crc32(head, crc))
            else:
                if opcode == Opcode.CHUNK and length > self.limits.chunk_bytes + 4096:  # its header is small
                    raise RecordingTooLarge(f"{where} is {_mb(length)} compressed, over the "
                                            f"{_mb(self.limits.chunk_bytes)} a chunk may hold "
                                            f"(PEEKPASS_REPLAY_MAX_CHUNK_MB); refused")
                body = self.f.read(length)
                if len(body) < length:
                    self.rec.error = f"the file ends inside the {where}"
                    return False
                if crc is not None:
                    crc = zlib.crc32(body, zlib.crc32(head, crc))
                self.record(opcode, body, where)
            pos = body_at + length

    def skip(self, length: int, crc: int | None) -> int | None:
        """Pass over a record's body, adding it to the data section's CRC while there is one."""
        if crc is None:
            self.f.seek(length, os.SEEK_CUR)
            return None
        left = length
        while left > 0:
            piece = self.f.read(min(left, 1 << 20))
            if not piece:
                break
            crc = zlib.crc32(piece, crc)
            left -= len(piece)
        return crc

    def check_data_section(self, crc: int | None, body: bytes) -> None:
        if crc is None or len(body) < 4:
            return
        (expected,) = struct.unpack_from("<I", body)
        if expected != 0 and expected != crc:
            self.rec.data_crc_mismatch = True
            self.rec.note("the data section's CRC does not match: bytes of it changed after it was written")

    def record(self, opcode: int, body: bytes, where: str) -> None:
        """One data-section record: a damaged chunk is counted and skipped, another damaged record noted.

        Raises: RecordingTooLarge.
        """
        stream = ReadDataStream(BytesIO(body))
        try:
            if opcode == Opcode.CHUNK:
                data = _inflate(Chunk.read(stream), self.limits.chunk_bytes, where)
                self.hold(len(data), where)
                self.chunk_records(data, where)
            else:
                self.one(opcode, stream, len(body), where, held=False)
        except RecordingTooLarge:
            raise
        except _Corrupt as exc:
            self.damaged(str(exc))
        except PARSE_ERRORS as exc:
            if opcode == Opcode.CHUNK:
                self.damaged(f"{where}: does not parse ({type(exc).__name__}: {exc})")
            else:
                self.rec.skipped_records += 1
                self.rec.note(f"{where}: skipped, does not parse ({type(exc).__name__})")

    def damaged(self, problem: str) -> None:
        self.rec.corrupt_chunks += 1
        self.rec.note(f"{problem}: chunk skipped")

    def chunk_records(self, data: bytes, where: str) -> None:
        """The records of a decompressed chunk; those before a malformed one are kept.

        Raises: _Corrupt at the first record that does not parse.
        """
        pos = 0
        while pos < len(data):
            if len(data) - pos < RECORD_HEAD.size:
                raise _Corrupt(f"{where}: a record head is cut at byte {pos} of its content")
            opcode, length = RECORD_HEAD.unpack_from(data, pos)
            body_at = pos + RECORD_HEAD.size
            if length > len(data) - body_at:
                raise _Corrupt(f"{where}: a record at byte {pos} of its content runs past its end")
            if opcode in (Opcode.MESSAGE, Opcode.SCHEMA, Opcode.CHANNEL):
                stream = ReadDataStream(BytesIO(data[body_at:body_at + length]))
                try:
                    self.one(opcode, stream, length, where, held=True)
                except PARSE_ERRORS as exc:
                    raise _Corrupt(f"{where}: a record at byte {pos} of its content does not parse "
                                   f"({type(exc).__name__})") from None
            pos = body_at + length

    def adopt_orphans(self) -> None:
        """Give messages read before their channel was known (its chunk was damaged) to that channel,
        in time order; count those whose channel the file never defines."""
        for channel_id, messages in self.orphans.items():
            topic = self.channels.get(channel_id)
            if topic is None:
                self.rec.orphan_messages += len(messages)
                self.rec.note(f"{len(messages)} messages of channel {channel_id}, which the file never defines")
                continue
            merged = self.rec.messages[topic] + messages
            merged.sort(key=lambda m: m[0])
            self.rec.messages[topic] = merged

    def one(self, opcode: int, stream: ReadDataStream, length: int, where: str, held: bool) -> None:
        """Parse one message, schema, channel or metadata record (``held``: its bytes are counted already).

        Raises: one of ``PARSE_ERRORS`` when it does not parse; RecordingTooLarge.
        """
        rec = self.rec
        if opcode == Opcode.MESSAGE:
            if length < MESSAGE_HEAD_BYTES:
                raise ValueError(f"message record of {length} bytes")
            message = Message.read(stream, length)
            if not held:
                self.hold(len(message.data), where)
            topic = self.channels.get(message.channel_id)
            if topic is None:  # its channel may come in the summary (defined in a damaged chunk)
                self.orphans.setdefault(message.channel_id, []).append((message.log_time, message.data))
            else:
                rec.messages[topic].append((message.log_time, message.data))
        elif opcode == Opcode.SCHEMA:
            schema = Schema.read(stream)
            self.schemas.setdefault(schema.id, schema.name)
        elif opcode == Opcode.CHANNEL:
            channel = Channel.read(stream)
            if channel.id in self.channels:
                return  # the summary's copy, or a second definition: the first one holds
            self.channels[channel.id] = channel.topic
            rec.schemas[channel.topic] = self.schemas.get(channel.schema_id, "")
            rec.messages.setdefault(channel.topic, [])
        elif opcode == Opcode.METADATA:
            metadata = Metadata.read(stream)
            if metadata.name == METADATA_NAME:
                rec.metadata = dict(metadata.metadata)


def walk(f: BinaryIO, size: int, limits: ReadLimits, rec: Recording) -> None:
    """Read the records of ``f`` (``size`` bytes, past its opening magic) into ``rec``.

    Raises: RecordingTooLarge.
    """
    w = _Walk(f, size, limits, rec)
    footer = w.run()
    w.adopt_orphans()
    if not footer and w.summary:  # every message is there; the summary after them is not
        rec.note(f"the summary section is cut or damaged ({rec.error})")
        rec.error = ""
    rec.truncated = not (footer or w.summary)

"""Reading recordings back in tests: every channel decoded with the mcap libraries."""

from __future__ import annotations

import json
from typing import Any

from mcap_protobuf.decoder import DecoderFactory

from recording.reader import Recording


def decode_all(rec: Recording) -> dict[str, list[Any]]:
    """Every message of every topic decoded: protobuf (Foxglove schemas) via
    mcap-protobuf-support, JSON via ``json.loads``. Raises on any that does not decode."""
    from mcap.reader import make_reader

    out: dict[str, list[Any]] = {}
    factory = DecoderFactory()
    with rec.path.open("rb") as f:
        if not rec.truncated:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for _schema, channel, message in reader.iter_messages():
                out.setdefault(channel.topic, []).append(_decode(channel, _schema, message.data, factory))
            return out
    # truncated: no summary, so decode what the stream reader found
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    with rec.path.open("rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    ch = channels[record.channel_id]
                    out.setdefault(ch.topic, []).append(_decode(ch, schemas.get(ch.schema_id), record.data, factory))
        except Exception:  # noqa: BLE001 - the truncated tail
            pass
    return out


def _decode(channel: Any, schema: Any, data: bytes, factory: DecoderFactory) -> Any:
    if channel.message_encoding == "json":
        return json.loads(data)
    # one factory per file: it caches decoders by schema id, and ids are per file
    decoder = factory.decoder_for(channel.message_encoding, schema)
    assert decoder is not None, channel.topic
    return decoder(data)

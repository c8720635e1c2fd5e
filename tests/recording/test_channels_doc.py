"""docs/RECORDING.md's channel table is the recorder's ``TOPICS``: names, schemas and rates."""

from __future__ import annotations

from pathlib import Path

from recording.channels import TOPICS

DOC = Path(__file__).resolve().parents[2] / "docs" / "RECORDING.md"
RATES = {"tick": "every tick", "change": "first tick of a file, then on change", "event": "when it happens"}


def test_the_docs_table_lists_every_channel_with_its_schema_and_rate() -> None:
    rows = [line.split("|")[1:4] for line in DOC.read_text().splitlines() if line.startswith("| `/")]
    table = [(name.strip().strip("`"), schema.strip(), rate.strip()) for name, schema, rate in rows]
    assert table == [(t.name, "JSON" if t.schema == "json" else t.schema, RATES[t.rate]) for t in TOPICS]

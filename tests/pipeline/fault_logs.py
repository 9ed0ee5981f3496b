"""Copies of the sample flight with the messages of one topic changed (or dropped), for
the fault tests: each bad message is made by the test that needs it."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from semfuse_cli.logs._typestores import ros2_store

Change = Callable[[Any], Any]


def rewrite_log(
    src: Path, dst: Path, changes: dict[str, Change], *, seconds: float | None = None
) -> Path:
    """``src`` (a ros2-profile MCAP) copied to ``dst``; each message on a topic of
    ``changes`` is deserialized, passed to its function and written back (None drops it).
    ``seconds``: only the messages of the log's first seconds."""
    store = ros2_store()
    with src.open("rb") as fin, dst.open("wb") as fout:
        writer = Writer(fout, compression=CompressionType.ZSTD)
        writer.start("ros2", "semfuse tests")
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        first = None
        for schema, channel, message in make_reader(fin).iter_messages():
            assert schema is not None
            first = message.log_time if first is None else first
            if seconds is not None and message.log_time - first > seconds * 1e9:
                break
            if schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(
                    schema.name, schema.encoding, schema.data
                )
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id], channel.metadata
                )
            data = message.data
            change = changes.get(channel.topic)
            if change is not None:
                changed = change(store.deserialize_cdr(data, schema.name))
                if changed is None:
                    continue
                data = bytes(store.serialize_cdr(changed, schema.name))
            writer.add_message(
                channels[channel.id], message.log_time, data, message.publish_time, message.sequence
            )
        writer.finish()  # type: ignore[no-untyped-call]
    return dst

"""Writing logs: chunked, zstd-compressed MCAP that survives a crash.

The writer closes the chunk in progress and hands it to the operating system at least every
``flush_interval_s`` seconds of wall time, so a crash or SIGKILL loses at most that much; a
background thread then fsyncs it (against power loss) without stalling the caller's loop.
"""

from __future__ import annotations

import base64
import json
import os
import threading
import time
import zlib
from pathlib import Path

from mcap.writer import CompressionType, Writer

from fastmap_cli import __version__
from fastmap_cli.log.schemas import load_schema, schema_for_topic, validate_message


def seconds_to_ns(t_s: float) -> int:
    """Seconds (float) to integer nanoseconds, rounded."""
    return int(round(t_s * 1e9))


class Base64Text(str):
    """Base64 text (``base64_text``): only ``A-Z a-z 0-9 + / =``, which JSON writes as they are."""

    __slots__ = ()


def base64_text(raw: bytes) -> Base64Text:
    """``raw`` in base64, marked so that ``dumps`` copies it instead of escaping it char by char."""
    return Base64Text(base64.b64encode(raw).decode("ascii"))


def _encode(value) -> str:
    return json.dumps(value, separators=(",", ":"), allow_nan=False)


def dumps(message: dict) -> bytes:
    """The JSON encoding used for every message: compact, keys in insertion order.

    A message with top-level ``Base64Text`` values (a grid's 2.5 MB of cells) is written key
    by key, those values copied between quotes: the same bytes as json.dumps, which escapes
    a string character by character (about 8 ms for a loop5 grid).
    """
    if type(message) is dict and any(type(v) is Base64Text for v in message.values()) \
            and all(type(k) is str for k in message):
        body = ",".join(_encode(k) + ":" + ('"' + v + '"' if type(v) is Base64Text else _encode(v))
                        for k, v in message.items())
        return ("{" + body + "}").encode()
    return _encode(message).encode()


class LogWriter:
    """Append JSON messages to an MCAP file.

    ``metadata`` maps record names (``robot``, ``source``, ...) to JSON-able dicts; each is
    stored as an MCAP metadata record ``{"json": <encoded dict>}``. ``attachments`` maps
    names to bytes (a simulated log attaches its course file). With ``validate=True``
    every message is checked against its channel schema before it is written.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        metadata: dict[str, dict] | None = None,
        attachments: dict[str, bytes] | None = None,
        flush_interval_s: float = 0.5,
        chunk_size: int = 256 * 1024,
        validate: bool = False,
        attachment_time_ns: int | None = None,
    ):
        self.path = Path(path)
        self._file = open(self.path, "wb")
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library=f"fastmap {__version__}")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._sequence: dict[str, int] = {}
        self._flush_interval_s = flush_interval_s
        self._last_flush = time.monotonic()
        self._validate = validate
        self._closed = False
        self._sync_wanted = threading.Event()
        self._syncer = threading.Thread(target=self._sync_loop, name="fastmap-log-fsync", daemon=True)
        self._syncer.start()
        for name, value in (metadata or {}).items():
            self.add_metadata(name, value)
        for name, data in (attachments or {}).items():
            self.add_attachment(name, data, create_time_ns=attachment_time_ns)
        self.flush()

    def _channel(self, topic: str, schema_name: str | None) -> int:
        channel_id = self._channels.get(topic)
        if channel_id is None:
            schema_name = schema_name or schema_for_topic(topic)
            schema_id = self._schemas.get(schema_name)
            if schema_id is None:
                schema_id = self._writer.register_schema(
                    name=schema_name,
                    encoding="jsonschema",
                    data=json.dumps(load_schema(schema_name)).encode(),
                )
                self._schemas[schema_name] = schema_id
            channel_id = self._writer.register_channel(
                topic=topic, message_encoding="json", schema_id=schema_id
            )
            self._channels[topic] = channel_id
            self._sequence[topic] = 0
        return channel_id

    def write(self, topic: str, log_time_ns: int, message: dict, *, schema: str | None = None) -> None:
        """Append ``message`` on ``topic`` at ``log_time_ns`` (integer nanoseconds)."""
        if self._validate:
            validate_message(schema or schema_for_topic(topic), message)
        self._append(topic, log_time_ns, dumps(message), schema)

    def write_encoded(self, topic: str, log_time_ns: int, data: bytes, *, schema: str | None = None) -> None:
        """Append a message already encoded as ``dumps`` encodes it (e.g. ``foxglove.poses_in_frame_json``)."""
        if self._validate:
            validate_message(schema or schema_for_topic(topic), json.loads(data))
        self._append(topic, log_time_ns, data, schema)

    def _append(self, topic: str, log_time_ns: int, data: bytes, schema: str | None) -> None:
        channel_id = self._channel(topic, schema)
        seq = self._sequence[topic]
        self._sequence[topic] = seq + 1
        t = int(log_time_ns)
        self._writer.add_message(
            channel_id=channel_id, log_time=t, data=data, publish_time=t, sequence=seq
        )
        if time.monotonic() - self._last_flush >= self._flush_interval_s:
            self.flush()

    def write_raw(self, topic: str, log_time_ns: int, data: bytes, channel_format: tuple[str, str, bytes, str]) -> None:
        """Append already-encoded ``data`` on ``topic``, registering the channel with
        ``channel_format`` = (schema name, schema encoding, schema data, message encoding)
        as another file stored it (``LogReader.channel_format``; used to copy logs)."""
        channel_id = self._channels.get(topic)
        if channel_id is None:
            name, encoding, schema_data, message_encoding = channel_format
            key = f"{name}\0{encoding}\0{zlib.crc32(schema_data)}"
            schema_id = self._schemas.get(key)
            if schema_id is None:
                schema_id = self._writer.register_schema(name=name, encoding=encoding, data=schema_data) if name else 0
                self._schemas[key] = schema_id
            channel_id = self._writer.register_channel(topic=topic, message_encoding=message_encoding,
                                                       schema_id=schema_id)
            self._channels[topic] = channel_id
            self._sequence[topic] = 0
        seq = self._sequence[topic]
        self._sequence[topic] = seq + 1
        t = int(log_time_ns)
        self._writer.add_message(channel_id=channel_id, log_time=t, data=bytes(data), publish_time=t, sequence=seq)

    def add_raw_metadata(self, name: str, data: dict[str, str]) -> None:
        """A metadata record as another file stored it (string -> string)."""
        self._writer.add_metadata(name=name, data=dict(data))

    def add_metadata(self, name: str, value: dict) -> None:
        self._writer.add_metadata(name=name, data={"json": json.dumps(value)})

    def add_attachment(self, name: str, data: bytes, media_type: str = "application/octet-stream",
                       create_time_ns: int | None = None) -> None:
        # A fixed create_time_ns (the simulator passes 0) keeps same-seed logs byte-identical.
        now = time.time_ns() if create_time_ns is None else int(create_time_ns)
        self._writer.add_attachment(
            create_time=now, log_time=now, name=name, media_type=media_type, data=data
        )

    def flush(self) -> None:
        """Close the chunk in progress, write it out, and have it fsynced in the background."""
        self._writer.flush()
        self._last_flush = time.monotonic()
        self._sync_wanted.set()

    def _sync_loop(self) -> None:
        while True:
            self._sync_wanted.wait()
            self._sync_wanted.clear()
            if self._closed:
                return
            try:
                os.fsync(self._file.fileno())
            except (OSError, ValueError):  # closed meanwhile: close() syncs itself
                return

    def _stop_syncer(self) -> None:
        self._closed = True
        self._sync_wanted.set()
        self._syncer.join(timeout=5)

    def close(self) -> None:
        """Write the summary and footer; the file is then a complete, indexed MCAP."""
        if self._closed:
            return
        self._stop_syncer()
        self._writer.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()

    def __enter__(self) -> "LogWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        # Also on an error mid-run: what was recorded stays a complete, indexed file.
        self.close()

"""Reading logs: intact files through the MCAP summary and indexes, damaged ones by a linear scan.

An intact file (footer and summary present, every chunk's CRC right) is read with mcap's
seeking reader: schemas, channels, metadata and attachments through the summary's indexes,
the messages chunk by chunk. Any other file (a recording that was killed has no footer) is
scanned record by record; every complete chunk is kept and the scan stops at the first
incomplete record. Both give the same messages for an intact file, in the same order.
"""

from __future__ import annotations

import json
import os
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator

from mcap.exceptions import EndOfFile
from mcap.reader import SeekingReader
from mcap.records import Attachment, Channel, Chunk, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from fastmap_cli.errors import UserError
from fastmap_cli.log.integrity import bad_attachments

MAGIC = b"\x89MCAP0\r\n"


@dataclass
class _Scan:
    """Everything a linear scan recovered."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    metadata: list[Metadata] = field(default_factory=list)
    attachments: list[Attachment] = field(default_factory=list)
    header: Header | None = None
    complete: bool = False
    error: str | None = None
    bad_chunks: int = 0


def _check_start(path: Path) -> None:
    """Raise UserError unless ``path`` starts like an MCAP file with a whole header."""
    if not path.exists():
        raise UserError(path, "no such file")
    if path.is_dir():
        raise UserError(path, "is a directory, not an MCAP log")
    size = path.stat().st_size
    if size == 0:
        raise UserError(path, "file is empty, not an MCAP log")
    with open(path, "rb") as f:
        head = f.read(len(MAGIC) + 9)
    if not head.startswith(MAGIC[: min(len(head), len(MAGIC))]) or len(head) < len(MAGIC):
        if MAGIC.startswith(head):
            raise UserError(path, "truncated inside the MCAP header")
        raise UserError(path, "not an MCAP file (bad magic bytes)")
    if len(head) < len(MAGIC) + 9 or head[len(MAGIC)] != 0x01:
        if len(head) < len(MAGIC) + 9:
            raise UserError(path, "truncated inside the MCAP header")
        raise UserError(path, "not an MCAP file (no header record after the magic)")
    header_len = int.from_bytes(head[len(MAGIC) + 1 : len(MAGIC) + 9], "little")
    if size < len(MAGIC) + 9 + header_len:
        raise UserError(path, "truncated inside the MCAP header")


def _read_indexed(path: Path) -> _Scan | None:
    """Everything in an intact file, read through its summary; None if the file has no summary
    or any record fails to read (then the linear scan decides what is left)."""
    try:
        with open(path, "rb") as f:
            reader = SeekingReader(f, validate_crcs=True)
            summary = reader.get_summary()
            if summary is None:
                return None
            return _Scan(
                schemas=dict(summary.schemas),
                channels=dict(summary.channels),
                # file order, as the scan sees them: LogReader sorts them into log-time order
                messages=[m for _, _, m in reader.iter_messages(log_time_order=False)],
                metadata=list(reader.iter_metadata()),
                attachments=list(reader.iter_attachments()),
                header=reader.get_header(),
                complete=True,
            )
    except Exception:  # noqa: BLE001 - whatever is wrong with the file, the scan reports it
        return None


def _scan(path: Path) -> _Scan:
    scan = _Scan()
    with open(path, "rb") as f:
        reader = StreamReader(f, skip_magic=False, emit_chunks=True, record_size_limit=1 << 30)
        try:
            for outer in reader.records:
                if isinstance(outer, Chunk):
                    try:
                        records = breakup_chunk(outer, validate_crc=True)
                    except Exception:  # noqa: BLE001 - a corrupt chunk is skipped, the rest kept
                        scan.bad_chunks += 1
                        continue
                else:
                    records = [outer]
                for record in records:
                    _keep(scan, record)
        except EndOfFile:
            scan.error = None if scan.complete else "the file ends before its footer: recording interrupted or file truncated"
        except Exception as exc:  # noqa: BLE001 - any parse failure ends the readable part
            scan.error = f"unreadable record ({type(exc).__name__}: {exc})"
    if scan.bad_chunks and scan.error is None:
        scan.error = f"{scan.bad_chunks} corrupt chunk(s) skipped"
    if scan.header is None:
        raise UserError(path, "truncated inside the MCAP header")
    return scan


def _keep(scan: _Scan, record) -> None:
    """File one record of a linear scan where it belongs."""
    if isinstance(record, Message):
        scan.messages.append(record)
    elif isinstance(record, Channel):
        scan.channels[record.id] = record
    elif isinstance(record, Schema):
        scan.schemas[record.id] = record
    elif isinstance(record, Metadata):
        scan.metadata.append(record)
    elif isinstance(record, Attachment):
        scan.attachments.append(record)
    elif isinstance(record, Header):
        scan.header = record
    elif isinstance(record, Footer):
        scan.complete = True


class LogReader:
    """A log opened for reading.

    ``damaged`` is True when the file has no valid footer/summary or a record could not be
    read; the messages are then those of every complete chunk. Messages come in log-time
    order as ``(topic, log_time_ns, message_dict)``.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        _check_start(self.path)
        scan = _read_indexed(self.path) or _scan(self.path)
        self.damaged = not scan.complete or scan.error is not None
        self.error = scan.error
        topic_of = {cid: ch.topic for cid, ch in scan.channels.items()}
        self.schema_of_topic: dict[str, str] = {}
        for ch in scan.channels.values():
            sch = scan.schemas.get(ch.schema_id)
            self.schema_of_topic[ch.topic] = sch.name if sch else ""
        self._channels = scan.channels
        self._schemas = scan.schemas
        msgs = [m for m in scan.messages if m.channel_id in topic_of]
        msgs.sort(key=lambda m: (m.log_time, m.channel_id, m.sequence))
        self._messages = msgs
        self._topic_of = topic_of
        self.metadata: dict[str, dict] = {}
        for md in scan.metadata:
            try:
                self.metadata[md.name] = json.loads(md.metadata["json"])
            except (KeyError, ValueError):
                self.metadata[md.name] = dict(md.metadata)
        self._raw_metadata = [(md.name, dict(md.metadata)) for md in scan.metadata]
        self.attachments: dict[str, bytes] = {a.name: a.data for a in scan.attachments}
        self._attachment_media = {a.name: a.media_type for a in scan.attachments}
        altered = [name for name in bad_attachments(self.path) if name in self.attachments]
        if altered:
            # an altered attachment (e.g. the course used as truth) is not used at all
            for name in altered:
                del self.attachments[name]
            self.damaged = True
            why = f"attachment {', '.join(altered)} fails its CRC check (altered or corrupt; left out)"
            self.error = why if self.error is None else f"{self.error}; {why}"

    def counts(self) -> dict[str, int]:
        """Message count per topic (topics with a channel but no message count 0)."""
        c = Counter(self._topic_of[m.channel_id] for m in self._messages)
        return {ch.topic: c.get(ch.topic, 0) for ch in self._channels.values()}

    def time_range_ns(self) -> tuple[int, int] | None:
        if not self._messages:
            return None
        return self._messages[0].log_time, self._messages[-1].log_time

    def __len__(self) -> int:
        return len(self._messages)

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[tuple[str, int, dict]]:
        """Yield ``(topic, log_time_ns, message)`` in log-time order."""
        wanted = set(topics) if topics is not None else None
        for m in self._messages:
            topic = self._topic_of[m.channel_id]
            if wanted is not None and topic not in wanted:
                continue
            try:
                yield topic, m.log_time, json.loads(m.data, parse_constant=_no_constant)
            except ValueError as exc:
                raise UserError(self.path, f"message on {topic} at {m.log_time} ns is not valid JSON: {exc}") from None

    def read_topic(self, topic: str) -> list[tuple[int, dict]]:
        """All messages of one topic as ``(log_time_ns, message)``."""
        return [(t, msg) for _, t, msg in self.messages([topic])]

    def raw_messages(self) -> Iterator[tuple[str, str, int, bytes]]:
        """``(topic, schema_name, log_time_ns, data)`` without decoding (for copying)."""
        for m in self._messages:
            topic = self._topic_of[m.channel_id]
            yield topic, self.schema_of_topic.get(topic, ""), m.log_time, m.data

    def channel_format(self, topic: str) -> tuple[str, str, bytes, str]:
        """``(schema name, schema encoding, schema data, message encoding)`` of ``topic``, as stored."""
        ch = next(c for c in self._channels.values() if c.topic == topic)
        sch = self._schemas.get(ch.schema_id)
        if sch is None:
            return "", "", b"", ch.message_encoding
        return sch.name, sch.encoding, bytes(sch.data), ch.message_encoding


def _no_constant(name: str):
    raise ValueError(f"{name} is not a JSON number")


def recover(src: str | os.PathLike, dst: str | os.PathLike) -> int:
    """Write a complete, indexed copy of every recoverable message of ``src`` to ``dst``.

    Messages, schemas, metadata and attachments are copied as stored (a log written by
    another tool keeps its own schemas). Returns the number of messages written; UserError
    when there is nothing to recover or ``dst`` cannot be written. ``dst`` is written to a
    temporary name and renamed at the end, so a failure never leaves a half-written file.
    """
    from fastmap_cli.log.writer import LogWriter

    reader = LogReader(src)
    if len(reader) == 0:
        raise UserError(src, "no recoverable messages; nothing written")
    dst = Path(dst)
    if dst.is_dir():
        raise UserError(dst, "is a directory; give the repaired log's file name, e.g. fixed.mcap")
    if not dst.parent.is_dir():
        raise UserError(dst, f"directory {str(dst.parent)!r} does not exist")
    tmp = dst.with_name(dst.name + ".partial")
    n = 0
    try:
        with LogWriter(tmp) as w:
            for name, data in reader._raw_metadata:
                w.add_raw_metadata(name, data)
            for name, data in reader.attachments.items():
                w.add_attachment(name, data, media_type=reader._attachment_media.get(name, "application/octet-stream"))
            for topic, _, t, data in reader.raw_messages():
                w.write_raw(topic, t, data, reader.channel_format(topic))
                n += 1
        os.replace(tmp, dst)
    except OSError as exc:
        raise UserError(dst, f"cannot write: {exc.strerror or exc}") from exc
    finally:
        if tmp.exists():
            tmp.unlink()
    return n

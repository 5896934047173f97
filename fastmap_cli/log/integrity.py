"""Attachment CRCs: the check the ``mcap`` library skips.

An MCAP attachment record ends with a CRC-32 of its fields (log_time, create_time, name,
media_type, data). Chunks carry their own CRC, which the reader's linear scan verifies; an
attachment sits outside the chunks, and a changed byte in a simulated log's attached course
would otherwise go unnoticed (and the SLAM would score against the altered course).
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

MAGIC_LEN = 8
OP_FOOTER, OP_ATTACHMENT = 0x02, 0x09


def bad_attachments(path: str | Path) -> list[str]:
    """Names of the attachments in the top level of ``path`` whose CRC does not match.

    Walks the top-level records (chunks are skipped by their length); stops at the footer or
    where the file ends or stops making sense (the linear scan reports that damage itself).
    A stored CRC of 0 means "not computed" (MCAP spec) and passes.
    """
    bad = []
    with open(path, "rb") as f:
        f.seek(0, 2)
        size = f.tell()
        f.seek(MAGIC_LEN)
        while True:
            head = f.read(9)
            if len(head) < 9:
                break
            opcode, length = head[0], struct.unpack("<Q", head[1:])[0]
            if f.tell() + length > size or opcode == OP_FOOTER:
                break
            if opcode != OP_ATTACHMENT:
                f.seek(length, 1)
                continue
            body = f.read(length)
            if length < 4 + 16 + 8:
                break
            stored = struct.unpack("<I", body[-4:])[0]
            if stored != 0 and zlib.crc32(body[:-4]) != stored:
                bad.append(_attachment_name(body))
    return bad


def _attachment_name(body: bytes) -> str:
    try:
        n = struct.unpack("<I", body[16:20])[0]
        return body[20:20 + n].decode("utf-8", "replace")
    except struct.error:
        return "?"

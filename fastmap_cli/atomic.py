"""Files that appear whole or not at all: write a temporary file beside the target, then
``os.replace`` it over the target (atomic on one file system).

One naming scheme: a plain file is written to ``.<name>.<pid>-<n>.tmp`` (hidden, unique per
process and call) and removed if the write fails; a log being recorded or converted is
written to ``<name>.partial`` (:func:`partial_path`), the name the user is told to recover
from after a crash.
"""

from __future__ import annotations

import contextlib
import itertools
import os
from pathlib import Path
from typing import Iterator

_calls = itertools.count()


def temp_path(path: str | os.PathLike) -> Path:
    """A fresh hidden temporary name beside ``path``."""
    path = Path(path)
    return path.with_name(f".{path.name}.{os.getpid()}-{next(_calls)}.tmp")


def partial_path(path: str | os.PathLike) -> Path:
    """``<path>.partial``: where a log is written until it is complete."""
    path = Path(path)
    return path.with_name(path.name + ".partial")


@contextlib.contextmanager
def replacing(path: str | os.PathLike, tmp: str | os.PathLike | None = None) -> Iterator[Path]:
    """Yield a temporary path to write to (``tmp``, or :func:`temp_path`); when the block ends
    without an error it replaces ``path``; on an error it is removed and ``path`` is untouched."""
    path = Path(path)
    tmp = Path(tmp) if tmp is not None else temp_path(path)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns ``path``."""
    with replacing(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns ``path``."""
    return write_bytes(path, text.encode("utf-8"))

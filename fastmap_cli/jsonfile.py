"""The one JSON writer of fastmap's output files (``metrics.json``, ``done.json``, summaries).

One policy for what JSON cannot hold: NaN and infinities become ``null``; numpy scalars and
arrays become plain numbers and lists; paths become strings. Files are written atomically.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

from fastmap_cli import atomic


def jsonable(value: Any) -> Any:
    """``value`` with NaN/inf -> None, numpy -> Python, tuples -> lists, paths -> str (recursively)."""
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):  # numpy scalars and arrays
        return jsonable(value.tolist())
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    return value


def dumps(value: Any, *, indent: int | None = 1) -> str:
    """Strict JSON text of ``value`` (see :func:`jsonable`), ending in a newline; TypeError for
    a value JSON has no form for."""
    return json.dumps(jsonable(value), indent=indent, allow_nan=False) + "\n"


def write_json(path: str | os.PathLike, value: Any, *, indent: int | None = 1) -> Path:
    """Write ``value`` as strict JSON to ``path`` atomically; returns ``path``."""
    return atomic.write_text(path, dumps(value, indent=indent))

"""Output paths: checked before a command starts, and write failures as one-line errors.

``check_output_dir`` / ``check_output_file`` refuse a path that cannot be created (a file
where a folder should be, a missing parent folder); :func:`writing` turns an ``OSError`` on a
file at or below the output path (read-only folder, full disk) into ``UserError(path,
"cannot write: ...")``. Other OSErrors stay internal errors (they are not the user's).
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

from fastmap_cli.errors import UserError


def check_output_dir(path: str | os.PathLike) -> Path:
    """``path`` as an output folder: it may exist (as a folder) or be created below a folder."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise UserError(p, "output exists and is not a directory")
    for parent in p.parents:
        if parent.exists():
            if not parent.is_dir():
                raise UserError(p, f"cannot create the output folder: {str(parent)!r} is a file")
            break
    return p


def check_output_file(path: str | os.PathLike) -> Path:
    """``path`` as an output file: not a folder, in a folder that exists."""
    p = Path(path)
    if p.is_dir():
        raise UserError(p, "is a directory; give a file name")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.exists():
        raise UserError(p, f"directory {str(parent)!r} does not exist")
    if not parent.is_dir():
        raise UserError(p, f"{str(parent)!r} is not a directory")
    return p


def _inside(filename, out: Path) -> bool:
    if filename is None:
        return False
    try:
        f, o = Path(os.fsdecode(filename)).resolve(), out.resolve()
    except (OSError, ValueError):
        return False
    return f == o or o in f.parents or (f.parent == o.parent and f.name.startswith(o.stem))


@contextlib.contextmanager
def writing(*outs: str | os.PathLike):
    """Report an OSError on one of ``outs`` (a file below it, or a sibling named like it, such
    as ``map.png.partial`` or ``map_1.png``) as a UserError naming it."""
    paths = [Path(o) for o in outs]
    try:
        yield
    except OSError as exc:
        for out in paths:
            if _inside(exc.filename, out) or _inside(getattr(exc, "filename2", None), out):
                raise UserError(out, f"cannot write: {exc.strerror or exc}") from exc
        raise

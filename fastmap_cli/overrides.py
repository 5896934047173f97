"""``--set GROUP.NAME=VALUE`` overrides for parameter trees made of dataclasses.

Both the simulator's and the SLAM's parameters are a dataclass whose fields are groups
(dataclasses of scalars); an assignment replaces one scalar, parsed to the field's type.
"""

from __future__ import annotations

import dataclasses

from fastmap_cli.errors import UserError


def parse_value(key: str, text: str, kind: type):
    """``text`` as a ``kind`` (bool, int, float or str); UserError naming ``key`` otherwise."""
    if kind is bool:
        low = text.lower()
        if low in ("1", "true", "yes", "on"):
            return True
        if low in ("0", "false", "no", "off"):
            return False
        raise UserError("--set", f"{key}: expected true or false (got {text!r})")
    if kind is str:
        return text
    try:
        return int(text) if kind is int else float(text)
    except ValueError:
        expected = "an integer" if kind is int else "a number"
        raise UserError("--set", f"{key}: expected {expected} (got {text!r})") from None


def apply_overrides(params, groups: tuple[str, ...], assignments, example: str) -> None:
    """Apply ``GROUP.NAME=VALUE`` assignments to ``params`` in place (its groups must be copies)."""
    for text in assignments or ():
        key, sep, value = str(text).partition("=")
        key = key.strip()
        group_name, dot, name = key.partition(".")
        if not sep or not dot:
            raise UserError("--set", f"{text!r}: expected GROUP.NAME=VALUE, e.g. {example}")
        if group_name not in groups:
            raise UserError("--set", f"{key!r}: unknown group {group_name!r} ({', '.join(groups)})")
        group = getattr(params, group_name)
        names = [f.name for f in dataclasses.fields(group)]
        if name not in names:
            raise UserError("--set", f"{key!r}: unknown parameter (known: {', '.join(names)})")
        setattr(group, name, parse_value(key, value.strip(), type(getattr(group, name))))

"""Course files as YAML: a safe loader that yields plain JSON data, or a one-line UserError.

Besides PyYAML's safe loader this refuses what a course never needs and a hostile file could
abuse: aliases (``*name``: an alias bomb of nine levels of anchors expands a 1 KB file to
gigabytes), dates (YAML 1.1 reads ``2024-01-01`` as a date; here it stays the string), and any
value that is not JSON (``!!binary``, ``!!set``, ``!!timestamp``, non-finite numbers).
"""

from __future__ import annotations

import math

from fastmap_cli.errors import UserError

MAX_BYTES = 4 * 2**20  # a course file is a few KB


def _loader():
    import yaml

    class CourseLoader(yaml.SafeLoader):
        def compose_node(self, parent, index):
            if self.check_event(yaml.events.AliasEvent):
                event = self.peek_event()
                raise yaml.composer.ComposerError(
                    None, None, f"aliases (*{event.anchor}) are not allowed in course files", event.start_mark)
            return super().compose_node(parent, index)

    timestamp = "tag:yaml.org,2002:timestamp"
    CourseLoader.yaml_implicit_resolvers = {
        ch: [(tag, rx) for tag, rx in resolvers if tag != timestamp]
        for ch, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }
    return CourseLoader


def load_yaml(raw: bytes, source: str):
    """The YAML document in ``raw`` as plain data (dict, list, str, int, float, bool, None)."""
    import yaml

    if len(raw) > MAX_BYTES:
        raise UserError(source, f"course file is {len(raw)} bytes; at most {MAX_BYTES} (is this a course file?)")
    try:
        doc = yaml.load(raw.decode("utf-8"), Loader=_loader())  # noqa: S506 - a SafeLoader subclass
    except UnicodeDecodeError:
        raise UserError(source, "not a text file (UTF-8 expected)") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise UserError(source, f"not valid YAML{where}: {problem}") from None
    except RecursionError:
        raise UserError(source, "not valid YAML: nested too deeply") from None
    problem = _not_plain(doc, "")
    if problem is not None:
        raise UserError(source, problem)
    return doc


def _not_plain(value, path: str, depth: int = 0) -> str | None:
    """What makes ``value`` not plain JSON data, naming the field; None if it is."""
    where = f"field {path}" if path else "the document"
    if depth > 50:
        return f"{where}: nested too deeply"
    if isinstance(value, dict):
        for k, v in value.items():
            if not isinstance(k, (str, int)) or isinstance(k, bool):
                return f"{where}: key {k!r} is not a name"
            problem = _not_plain(v, f"{path}.{k}" if path else str(k), depth + 1)
            if problem:
                return problem
        return None
    if isinstance(value, list):
        for i, v in enumerate(value):
            problem = _not_plain(v, f"{path}[{i}]", depth + 1)
            if problem:
                return problem
        return None
    if isinstance(value, float) and not math.isfinite(value):
        return f"{where}: must be a finite number (got {value})"
    if value is None or isinstance(value, (str, int, float, bool)):
        return None
    return f"{where}: a YAML {type(value).__name__} is not allowed here (quote it to make it text)"

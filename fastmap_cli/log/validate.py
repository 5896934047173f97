"""Schema checks of whole logs: the first message that does not match its channel schema.

Readers of logs (the SLAM, the viewer) call :func:`check_messages` before decoding fields,
so a malformed message is one UserError naming the file, topic, time and field, not an
internal error deep inside the numeric code.
"""

from __future__ import annotations

import functools

from fastmap_cli.errors import UserError


@functools.lru_cache(maxsize=None)
def _validator(schema_name: str):
    import jsonschema

    from fastmap_cli.log.schemas import load_schema

    schema = load_schema(schema_name)
    return jsonschema.validators.validator_for(schema)(schema)


def problem(schema_name: str, value) -> str | None:
    """``"field: what is wrong"`` for the most relevant schema error of ``value``, or None."""
    import jsonschema

    errors = list(_validator(schema_name).iter_errors(value))
    if not errors:
        return None
    e = jsonschema.exceptions.best_match(errors)
    where = ".".join(str(p) for p in e.absolute_path) or "(top level)"
    return f"{where}: {' '.join(e.message.split())[:160]}"


def check_messages(reader, source, topics=None, extra=None) -> None:
    """UserError(source, ...) for the first message on ``topics`` (default: every topic with a
    fastmap schema) that does not match its schema; ``extra(topic, msg)`` may add a check
    returning a problem string."""
    from fastmap_cli.log.schemas import schema_for_topic

    present = reader.counts()
    wanted = []
    for t in (present if topics is None else [t for t in topics if t in present]):
        try:
            wanted.append((t, schema_for_topic(t)))
        except KeyError:
            continue
    schema_of = dict(wanted)
    for topic, t_ns, msg in reader.messages(list(schema_of)):
        why = problem(schema_of[topic], msg) or (extra(topic, msg) if extra is not None else None)
        if why is not None:
            raise UserError(source, f"{topic} message at {t_ns} ns: {why}")

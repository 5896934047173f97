"""What a log must satisfy before the SLAM reads it: one UserError naming the first problem.

The robot description must match its schema (``fastmap.RobotDescription``) and, for the
omni-wheel robot, have solvable wheel geometry and an ordered pot coding; every message on a
raw channel must match its channel schema (so no missing fields, wrong types, negative
times), its ``t`` must be at most :data:`MAX_T` s, and a ``/us/ticks`` message needs one
``sample_t`` per sonar. NaN and Infinity are refused by the reader itself (they are not JSON).
"""

from __future__ import annotations

import functools

from fastmap_cli.errors import UserError

MAX_T = 1e7  # s (115 days): a later time is a corrupt field, and would blow up the grids
RAW_TOPICS = ("/ir/adc", "/us/ticks", "/motor/pots", "/truth/pose", "/odom/pose", "/laser/scan")


@functools.lru_cache(maxsize=None)
def _validator(schema_name: str):
    import jsonschema

    from fastmap_cli.log.schemas import load_schema

    schema = load_schema(schema_name)
    return jsonschema.validators.validator_for(schema)(schema)


def _first_error(schema_name: str, value) -> str | None:
    import jsonschema

    errors = list(_validator(schema_name).iter_errors(value))
    if not errors:
        return None
    e = jsonschema.exceptions.best_match(errors)
    where = ".".join(str(p) for p in e.absolute_path) or "(top level)"
    return f"{where}: {' '.join(e.message.split())[:160]}"


def check_robot(desc, source) -> None:
    """UserError(source, ...) unless ``desc`` is a usable robot description."""
    from fastmap_cli.log.schemas import METADATA_SCHEMAS
    from fastmap_cli.robot_description import description_problem

    if not isinstance(desc, dict):
        raise UserError(source, "log has no usable 'robot' metadata record (robot description)")
    problem = _first_error(METADATA_SCHEMAS["robot"], desc)
    if problem is not None:
        raise UserError(source, f"robot description: {problem}")
    if (desc.get("motion") or {}).get("model") == "differential":
        return
    missing = [k for k in ("wheels", "pots") if k not in desc]
    if missing:
        raise UserError(source, f"robot description: no {missing[0]!r} (needed for the omni-wheel motion)")
    problem = description_problem(desc)
    if problem is not None:
        raise UserError(source, f"robot description: {problem[0]}: {problem[1]}")


def check_messages(reader, source) -> None:
    """UserError(source, ...) for the first raw-channel message the SLAM could not use."""
    from fastmap_cli.log.schemas import SCHEMA_FOR_TOPIC

    for topic, t_ns, msg in reader.messages([t for t in RAW_TOPICS if t in reader.counts()]):
        where = f"{topic} message at {t_ns} ns"
        problem = _first_error(SCHEMA_FOR_TOPIC[topic], msg)
        if problem is not None:
            raise UserError(source, f"{where}: {problem}")
        t = msg.get("t")
        if isinstance(t, (int, float)) and t > MAX_T:
            raise UserError(source, f"{where}: t = {t:g} s is beyond {MAX_T:g} s")
        if topic == "/us/ticks" and len(msg["sample_t"]) != len(msg["ticks"]):
            raise UserError(source, f"{where}: {len(msg['ticks'])} ticks but {len(msg['sample_t'])} sample_t "
                                    "(one per sonar)")


def check_reader(reader, source) -> None:
    """Both checks on an open ``LogReader`` (UserError naming ``source``)."""
    check_robot(reader.metadata.get("robot"), source)
    check_messages(reader, source)

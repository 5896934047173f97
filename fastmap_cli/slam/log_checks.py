"""What a log must satisfy before the SLAM reads it: one UserError naming the first problem.

The robot description must match its schema (``fastmap.RobotDescription``) and, for the
omni-wheel robot, have solvable wheel geometry and an ordered pot coding; every message on a
raw channel must match its channel schema (so no missing fields, wrong types, negative
times), its ``t`` must be at most :data:`MAX_T` s, and a ``/us/ticks`` message needs one
``sample_t`` per sonar. NaN and Infinity are refused by the reader itself (they are not JSON).
"""

from __future__ import annotations

from fastmap_cli.errors import UserError
from fastmap_cli.log.validate import check_messages as _check_messages
from fastmap_cli.log.validate import problem as _first_error

MAX_T = 1e7  # s (115 days): a later time is a corrupt field, and would blow up the grids
RAW_TOPICS = ("/ir/adc", "/us/ticks", "/motor/pots", "/truth/pose", "/odom/pose", "/laser/scan")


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

    def extra(topic: str, msg: dict) -> str | None:
        t = msg.get("t")
        if isinstance(t, (int, float)) and t > MAX_T:
            return f"t = {t:g} s is beyond {MAX_T:g} s"
        if topic == "/us/ticks" and len(msg["sample_t"]) != len(msg["ticks"]):
            return f"{len(msg['ticks'])} ticks but {len(msg['sample_t'])} sample_t (one per sonar)"
        return None

    _check_messages(reader, source, RAW_TOPICS, extra)


def check_reader(reader, source) -> None:
    """Both checks on an open ``LogReader`` (UserError naming ``source``)."""
    check_robot(reader.metadata.get("robot"), source)
    check_messages(reader, source)

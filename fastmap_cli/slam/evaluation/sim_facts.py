"""The simulator's facts about a run (``sim`` metadata record of a simulated log) for metrics.json.

``fastmap sim`` writes, at the end of a run, a metadata record ``sim`` (schema
``schemas/fastmap.SimFacts.json``): ``collision_steps`` (motion substeps refused because the
robot would have hit an object), ``pinned_seconds`` (the simulated time they cover),
``final_waypoint_distance_m`` (true end position to the last waypoint), ... A filter that
loses track on such a run is not necessarily at fault, so the run's metrics carry them.
"""

from __future__ import annotations

import math

# Same thresholds as the simulator's warnings (fastmap_cli/devices/sim/run.py).
PINNED_WARN_S = 0.0
FAR_WARN_M = 0.5


def sim_facts(metadata: dict) -> dict:
    """metrics.json entries from a log's metadata records (``{}`` when the log has no ``sim`` record).

    Returns ``{"sim_collision_steps": int, "sim_pinned_seconds": float,
    "sim_final_waypoint_distance_m": float, "sim_pinned": bool, "sim_far_from_goal": bool}``:
    ``sim_pinned`` when any motion substep was refused, ``sim_far_from_goal`` when the robot
    ended more than 0.5 m from its last waypoint. Missing or malformed fields give None.
    """
    rec = (metadata or {}).get("sim")
    if not isinstance(rec, dict):
        return {}
    steps = _number(rec.get("collision_steps"))
    pinned = _number(rec.get("pinned_seconds"))
    dist = _number(rec.get("final_waypoint_distance_m"))
    return {
        "sim_collision_steps": None if steps is None else int(steps),
        "sim_pinned_seconds": pinned,
        "sim_final_waypoint_distance_m": dist,
        "sim_pinned": None if steps is None or pinned is None else bool(steps > 0 and pinned > PINNED_WARN_S),
        "sim_far_from_goal": None if dist is None else bool(dist > FAR_WARN_M),
    }


def _number(v) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        return None
    return float(v)

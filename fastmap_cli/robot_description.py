"""The robot description stored in every log's ``robot`` metadata record.

A description is a plain JSON-able dict (schema ``schemas/fastmap.RobotDescription.json``):

- ``wheels``: ``count``, ``diameter`` (m), ``base_radius`` (m, centre to wheel contact),
  ``angles`` (rad, wheel positions around the centre; each wheel drives along the tangent,
  counter-clockwise positive), ``max_wheel_speed`` (m/s of wheel rim at +10 V).
- ``pots``: ``stop`` (0x40), ``max`` (127), ``volts_full_scale`` (10.0): code c gives
  ``(c - stop) / (max + 1 - stop) * volts_full_scale`` volts, linear in wheel speed.
- ``sensors``: list of ``{"id", "kind": "ir"|"sonar"|"laser", "x", "y", "yaw"}`` in the
  robot frame (m, rad; x forward, y left). The i-th ``ir`` entry is index i of ``/ir/adc``,
  the i-th ``sonar`` entry index i of ``/us/ticks``.
- ``timing``: ``motion_tick`` (0.3 s), ``measure_tick`` (0.1 s), ``sonar_slot`` (0.022 s).
- ``calibration``: ``ir`` (``a``, ``b``: distance_mm = a / (adc - b); ``min_range``,
  ``max_range`` m) and ``sonar`` (``tick_s`` 100 us, ``speed_of_sound`` m/s, ranges).
"""

from __future__ import annotations

import copy
import math

import numpy as np

ROBOT_RADIUS = 0.20  # m, rim of the thesis robot's base

# Thesis chapter 5: three 16 cm omni-wheels at 120 degrees; six SRF04 equally spaced on
# the rim; six GP2D12 "somewhat more pairwise" because the wheels take room on the rim.
_WHEEL_DEG = (30.0, 150.0, 270.0)
_SONAR_DEG = (0.0, 60.0, 120.0, 180.0, 240.0, 300.0)
_IR_DEG = (70.0, 110.0, 190.0, 230.0, 310.0, 350.0)


def _mount(kind: str, index: int, deg: float, radius: float) -> dict:
    a = math.radians(deg)
    return {
        "id": f"{kind}{index}",
        "kind": kind,
        "x": round(radius * math.cos(a), 6),
        "y": round(radius * math.sin(a), 6),
        "yaw": round(a, 6),
    }


def thesis_robot(ir_degrees: tuple[float, ...] = _IR_DEG, sonar_degrees: tuple[float, ...] = _SONAR_DEG) -> dict:
    """The thesis robot; other IR/sonar placements (degrees) give its variants."""
    sensors = [_mount("ir", i, d, ROBOT_RADIUS - 0.01) for i, d in enumerate(ir_degrees)]
    sensors += [_mount("sonar", i, d, ROBOT_RADIUS) for i, d in enumerate(sonar_degrees)]
    return {
        "name": "thesis-omni",
        "radius": ROBOT_RADIUS,
        "wheels": {
            "count": 3,
            "diameter": 0.16,
            "base_radius": 0.17,
            "angles": [round(math.radians(d), 6) for d in _WHEEL_DEG],
            "max_wheel_speed": 0.5,
        },
        "pots": {"stop": 0x40, "max": 127, "volts_full_scale": 10.0},
        "sensors": sensors,
        "timing": {"motion_tick": 0.3, "measure_tick": 0.1, "sonar_slot": 0.022},
        "calibration": {
            "ir": {"a": 50000.0, "b": 15.0, "min_range": 0.08, "max_range": 0.80, "beam_width": 0.08},
            "sonar": {
                "tick_s": 1e-4,
                "speed_of_sound": 343.0,
                "min_range": 0.03,
                "max_range": 3.7,
                "half_angle": math.radians(40.0),
            },
        },
    }


def alternative_robot() -> dict:
    """The robot of the alternative course (thesis 6.1): 4 IR at 30, 90, 270, 330 degrees."""
    d = thesis_robot(ir_degrees=(30.0, 90.0, 270.0, 330.0))
    d["name"] = "thesis-omni-4ir"
    return d


def sensors_of_kind(description: dict, kind: str) -> list[dict]:
    """The mounts of one kind, in channel index order."""
    return [s for s in description["sensors"] if s["kind"] == kind]


def sensor_mounts(description: dict, kind: str) -> np.ndarray:
    """(n, 3) float64 mounts (x m, y m, yaw rad) in the robot frame of one kind, in channel order."""
    rows = [(s["x"], s["y"], s["yaw"]) for s in sensors_of_kind(description, kind)]
    return np.asarray(rows, np.float64).reshape(-1, 3)


def with_overrides(description: dict, overrides: dict | None) -> dict:
    """A deep copy of ``description`` with nested keys of ``overrides`` replaced."""
    out = copy.deepcopy(description)

    def merge(dst: dict, src: dict) -> None:
        for k, v in src.items():
            if isinstance(v, dict) and isinstance(dst.get(k), dict):
                merge(dst[k], v)
            else:
                dst[k] = copy.deepcopy(v)

    merge(out, overrides or {})
    return out


def description_problem(description: dict) -> tuple[str, str] | None:
    """The first inconsistency of a (course-overridden) description: ``(field, what is wrong)``.

    The course schema bounds each value; this checks what spans fields: the wheel geometry
    must be solvable, the pot coding ordered, each sensor range non-empty, and the robot must
    carry at least one IR or sonar sensor.
    """
    import numpy as np

    from fastmap_cli.kinematics import wheel_matrix

    if np.linalg.cond(wheel_matrix(description)) > 1e6:
        return "wheels.angles", "the three wheels cannot drive every motion (angles too close together)"
    pots = description["pots"]
    if not pots["stop"] < pots["max"]:
        return "pots.stop", f"must be < pots.max ({pots['max']}) (got {pots['stop']})"
    for kind in ("ir", "sonar"):
        cal = description.get("calibration", {}).get(kind, {})
        if "min_range" in cal and "max_range" in cal and not cal["min_range"] < cal["max_range"]:
            return f"calibration.{kind}.min_range", f"must be < calibration.{kind}.max_range ({cal['max_range']:g})"
    if not any(s["kind"] in ("ir", "sonar") for s in description["sensors"]):
        return "sensors", "the robot needs at least one ir or sonar sensor"
    ids = [s["id"] for s in description["sensors"]]
    if len(set(ids)) != len(ids):
        return "sensors", "sensor ids must be unique"
    return None

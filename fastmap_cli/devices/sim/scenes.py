"""Small programmatic scenes (tests, experiments): a course from a few objects, no file needed."""

from __future__ import annotations

import yaml

from fastmap_cli.course import Course, parse_course
from fastmap_cli.kinematics import wrap_angle


def wall(id: str, x0: float, y0: float, x1: float, y1: float, material: str = "wood") -> dict:
    return {"id": id, "shape": "polyline", "material": material, "points": [[x0, y0], [x1, y1]]}


def pole(id: str, x: float, y: float, radius: float = 0.02, material: str = "wood") -> dict:
    return {"id": id, "shape": "circle", "material": material, "center": [x, y], "radius": radius}


def scene(objects: list[dict], start=(1.0, 1.0, 0.0), *, world=(0.0, 0.0, 8.0, 8.0), waypoints=None,
          speed: float = 0.2, variant: str = "thesis", overrides: dict | None = None, name: str = "scene",
          materials: dict | None = None) -> Course:
    """A validated course with ``objects`` (course-file dicts) and the robot at ``start``."""
    x, y, th = start
    doc = {
        "name": name,
        "world": {"xmin": world[0], "ymin": world[1], "xmax": world[2], "ymax": world[3]},
        "objects": objects,
        "robot": {"variant": variant, "start": {"x": x, "y": y, "theta": th},
                  "waypoints": waypoints if waypoints is not None else [[x, y]], "speed": speed},
    }
    if overrides:
        doc["robot"]["overrides"] = overrides
    if materials:
        doc["materials"] = materials
    return parse_course(yaml.safe_dump(doc), f"<scene {name}>")


def heading_for(yaw_in_robot: float, world_direction: float) -> float:
    """Robot heading that points a sensor mounted at ``yaw_in_robot`` towards ``world_direction`` (rad)."""
    return wrap_angle(world_direction - yaw_in_robot)

"""Loading and validating course files: :func:`course_path`, :func:`load_course`, :func:`parse_course`.

A file is read with the safe YAML loader (:mod:`fastmap_cli.course.yaml_loader`), checked against
``schemas/course.schema.json`` (the first error phrased as ``field X: what is wrong``), then
built into a :class:`~fastmap_cli.course.model.Course` with the checks a schema cannot make:
world extent, materials, duplicate ids, objects inside the world, the robot's start and
waypoints clear of objects, the drive's length, and the ``prior`` section.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
from pathlib import Path

import numpy as np

from fastmap_cli.course.geometry import _owner_of_segment, _point_segment_distance
from fastmap_cli.course.model import BUILTIN_MATERIALS, Course, CourseObject, Material
from fastmap_cli.errors import UserError
from fastmap_cli.paths import COURSES_DIR, SCHEMAS_DIR

MAX_WORLD_M = 1000.0     # m, largest world extent
MAX_DRIVE_S = 36000.0    # s, longest drive along the waypoints at the course speed


def course_path(name_or_path: str | os.PathLike) -> Path:
    """A course file by path, or by bare name from the bundled ``courses/`` folder."""
    p = Path(name_or_path)
    if p.exists() or p.suffix:
        return p
    bundled = COURSES_DIR / f"{p.name}.yaml"
    return bundled if bundled.exists() else p


def load_course(path: str | os.PathLike) -> Course:
    """Load and validate a course file (UserError naming the file and field on bad input)."""
    p = course_path(path)
    if not p.exists():
        raise UserError(p, "no such course file")
    if p.is_dir():
        raise UserError(p, "is a directory, not a course file")
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise UserError(p, f"cannot read: {exc.strerror or exc}") from None
    return parse_course(data, source=str(p))


def parse_course(text: bytes | str, source: str = "course.yaml") -> Course:
    """Validate course YAML text (e.g. a log's ``course.yaml`` attachment) and build a Course."""
    from fastmap_cli.course.yaml_loader import load_yaml

    raw = text.encode() if isinstance(text, str) else bytes(text)
    doc = load_yaml(raw, source)
    if not isinstance(doc, dict):
        raise UserError(source, "a course file must be a YAML mapping (name, world, objects, robot)")
    _validate_schema(doc, source)
    return _build(doc, raw, source)


@functools.lru_cache(maxsize=1)
def _schema_validator():
    import jsonschema

    with open(SCHEMAS_DIR / "course.schema.json", encoding="utf-8") as f:
        schema = json.load(f)
    cls = jsonschema.validators.validator_for(schema)
    return cls(schema)


def _path_str(parts) -> str:
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out or "(top level)"


def _join(path: str, name: str) -> str:
    return name if path == "(top level)" else f"{path}.{name}"


def _describe(error) -> str:
    """One phrase for a jsonschema error: 'field X: what is wrong'."""
    path = _path_str(error.absolute_path)
    v, val = error.validator, error.validator_value
    if "propertyNames" in error.absolute_schema_path:
        allowed = ", ".join(val) if v == "enum" else "?"
        return f"field {_join(path, str(error.instance))}: not a field of this shape (allowed: {allowed})"
    if v == "required":
        missing = [k for k in val if not (isinstance(error.instance, dict) and k in error.instance)]
        return f"field {_join(path, missing[0] if missing else '?')}: missing (required)"
    if v == "additionalProperties":
        extra = sorted(set(error.instance) - set(error.schema.get("properties", {})))
        return f"field {_join(path, extra[0] if extra else '?')}: unknown field"
    if v == "type":
        names = {"number": "a number", "string": "a string", "array": "a list", "object": "a mapping",
                 "boolean": "true or false", "integer": "an integer"}
        want = " or ".join(names.get(t, t) for t in (val if isinstance(val, list) else [val]))
        return f"field {path}: must be {want} (got {_short(error.instance)})"
    if v == "exclusiveMinimum":
        return f"field {path}: must be > {val:g} (got {_short(error.instance)})"
    if v == "minimum":
        return f"field {path}: must be >= {val:g} (got {_short(error.instance)})"
    if v == "maximum":
        return f"field {path}: must be <= {val:g} (got {_short(error.instance)})"
    if v == "enum":
        return f"field {path}: must be one of {', '.join(map(str, val))} (got {_short(error.instance)})"
    if v in ("minItems", "maxItems"):
        if error.schema.get("minItems") == error.schema.get("maxItems"):
            return f"field {path}: must have exactly {val} entries (got {len(error.instance)})"
        word = "at least" if v == "minItems" else "at most"
        return f"field {path}: must have {word} {val} entries (got {len(error.instance)})"
    if v == "minLength":
        return f"field {path}: must not be empty"
    return f"field {path}: {error.message}"


def _short(value) -> str:
    text = json.dumps(value) if not isinstance(value, str) else repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _validate_schema(doc: dict, source: str) -> None:
    import jsonschema

    errors = list(_schema_validator().iter_errors(doc))
    if not errors:
        return
    # Report the first problem in document order; among equals, the most specific one.
    best = jsonschema.exceptions.best_match(errors)
    first = min(errors, key=lambda e: [str(p) for p in e.absolute_path]) if best is None else best
    raise UserError(source, _describe(first))


def _make_object(d: dict) -> CourseObject:
    shape = d["shape"]
    if shape == "box":
        return CourseObject(d["id"], shape, d["material"], center=tuple(map(float, d["center"])),
                            size=tuple(map(float, d["size"])), yaw=float(d.get("yaw", 0.0)))
    if shape == "circle":
        return CourseObject(d["id"], shape, d["material"], center=tuple(map(float, d["center"])),
                            radius=float(d["radius"]))
    return CourseObject(d["id"], shape, d["material"],
                        points=tuple(tuple(map(float, p)) for p in d["points"]),
                        closed=bool(d.get("closed", False)))


def _build(doc: dict, raw: bytes, source: str) -> Course:
    from fastmap_cli.robot_description import alternative_robot, description_problem, thesis_robot, with_overrides

    def fail(field_path: str, what: str):
        raise UserError(source, f"field {field_path}: {what}")

    w = doc["world"]
    world = (float(w["xmin"]), float(w["ymin"]), float(w["xmax"]), float(w["ymax"]))
    if world[2] <= world[0]:
        fail("world.xmax", f"must be > world.xmin ({world[0]:g})")
    if world[3] <= world[1]:
        fail("world.ymax", f"must be > world.ymin ({world[1]:g})")
    for axis, size in (("x", world[2] - world[0]), ("y", world[3] - world[1])):
        if size > MAX_WORLD_M:
            fail("world", f"is {size:g} m across in {axis}; at most {MAX_WORLD_M:g} m (a course for a small robot)")

    mats = dict(BUILTIN_MATERIALS)
    for name, over in (doc.get("materials") or {}).items():
        base = mats.get(name, Material(name))
        mats[name] = dataclasses.replace(base, **over)
    materials = list(mats.values())

    def check_object(d: dict, where: str) -> CourseObject:
        if d["material"] not in mats:
            fail(f"{where}.material", f"unknown material {d['material']!r} (known: {', '.join(mats)})")
        if d["shape"] == "polyline" and d.get("closed") and len(d["points"]) < 3:
            fail(f"{where}.points", "a closed polyline needs at least 3 points")
        obj = _make_object(d)
        v = obj.vertices()
        eps = 1e-9
        outside = (v[:, 0] < world[0] - eps) | (v[:, 0] > world[2] + eps) | (v[:, 1] < world[1] - eps) | (v[:, 1] > world[3] + eps)
        if outside.any():
            x, y = v[np.argmax(outside)]
            fail(where, f"object {obj.id!r} reaches outside the world ({x:.3f}, {y:.3f})")
        return obj

    objects: list[CourseObject] = []
    seen: dict[str, int] = {}
    for i, d in enumerate(doc["objects"]):
        if d["id"] in seen:
            fail(f"objects[{i}].id", f"duplicate id {d['id']!r} (also objects[{seen[d['id']]}])")
        seen[d["id"]] = i
        objects.append(check_object(d, f"objects[{i}]"))
    if w.get("enclose") is not None:
        if w["enclose"] not in mats:
            fail("world.enclose", f"unknown material {w['enclose']!r} (known: {', '.join(mats)})")
        x0, y0, x1, y1 = world
        objects.append(CourseObject("world_border", "polyline", w["enclose"],
                                    points=((x0, y0), (x1, y0), (x1, y1), (x0, y1)), closed=True))

    r = doc["robot"]
    robot = alternative_robot() if r.get("variant", "thesis") == "alternative" else thesis_robot()
    robot = with_overrides(robot, r.get("overrides"))
    problem = description_problem(robot)
    if problem is not None:
        fail(f"robot.overrides.{problem[0]}", problem[1])
    radius = float(robot.get("radius", 0.2))
    start = (float(r["start"]["x"]), float(r["start"]["y"]), float(r["start"]["theta"]))
    waypoints = np.array([[float(p[0]), float(p[1])] for p in r["waypoints"]], dtype=np.float64).reshape(-1, 2)

    segs = np.concatenate([o.segments() for o in objects]) if objects else np.zeros((0, 4))

    def check_disc(x: float, y: float, where: str, what: str) -> None:
        if not (world[0] + radius <= x <= world[2] - radius and world[1] + radius <= y <= world[3] - radius):
            fail(where, f"{what} ({x:g}, {y:g}) is outside the world (or closer than the robot radius {radius:g} m to its border)")
        if len(segs):
            d = _point_segment_distance(np.array([x, y]), segs)
            k = int(np.argmin(d))
            owner = _owner_of_segment(objects, k)
            if d[k] < radius:
                fail(where, f"the robot (radius {radius:g} m) at {what} ({x:g}, {y:g}) overlaps object {owner.id!r}")
        for o in objects:
            if o.id != "world_border" and o.contains(np.array([[x, y]]))[0]:
                fail(where, f"{what} ({x:g}, {y:g}) is inside object {o.id!r}")

    check_disc(start[0], start[1], "robot.start", "the start pose")
    for i, (x, y) in enumerate(waypoints):
        check_disc(float(x), float(y), f"robot.waypoints[{i}]", f"waypoint {i}")

    path = np.vstack([np.asarray(start[:2])[None, :], waypoints])
    drive_s = float(np.hypot(*np.diff(path, axis=0).T).sum()) / float(r.get("speed", 0.2))
    if drive_s > MAX_DRIVE_S:
        fail("robot.speed", f"the path takes {drive_s:.0f} s at {r.get('speed', 0.2):g} m/s; at most {MAX_DRIVE_S:.0f} s")

    prior_objects = _build_prior(doc.get("prior") or {}, objects, check_object, fail)
    return Course(
        name=doc["name"],
        world=world,
        start=start,
        waypoints=waypoints,
        speed=float(r.get("speed", 0.2)),
        robot=robot,
        objects=objects,
        prior_objects=prior_objects,
        materials=materials,
        raw_text=raw,
        source=source,
        description=doc.get("description", ""),
    )


def _build_prior(prior: dict, objects: list[CourseObject], check_object, fail) -> list[CourseObject]:
    by_id = {o.id: o for o in objects}
    out = {o.id: o for o in objects}
    moved_ids: set[str] = set()
    for i, m in enumerate(prior.get("moved") or []):
        where = f"prior.moved[{i}]"
        obj = by_id.get(m["id"])
        if obj is None:
            fail(f"{where}.id", f"no object {m['id']!r} in objects")
        if m["id"] in moved_ids:
            fail(f"{where}.id", f"object {m['id']!r} is moved twice")
        moved_ids.add(m["id"])
        d = obj.to_dict()
        for key in ("center", "yaw", "points"):
            if key in m:
                if key == "points" and obj.shape != "polyline":
                    fail(f"{where}.points", f"only polylines have points ({m['id']!r} is a {obj.shape})")
                if key in ("center", "yaw") and obj.shape == "polyline":
                    fail(f"{where}.{key}", f"a polyline is moved by its points, not {key}")
                d[key] = m[key]
        if len(m) == 1:
            fail(where, "a moved object needs a new center, yaw or points")
        out[m["id"]] = check_object(d, where)
    for i, oid in enumerate(prior.get("removed") or []):
        if oid not in by_id:
            fail(f"prior.removed[{i}]", f"no object {oid!r} in objects")
        if oid in moved_ids:
            fail(f"prior.removed[{i}]", f"object {oid!r} is both moved and removed")
        out.pop(oid, None)
    for i, d in enumerate(prior.get("added") or []):
        if d["id"] in out or d["id"] in by_id:
            fail(f"prior.added[{i}].id", f"id {d['id']!r} already used by an object")
        out[d["id"]] = check_object(d, f"prior.added[{i}]")
    return list(out.values())

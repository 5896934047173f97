"""Course files: loading, validation, geometry and rasterisation.

A course (``courses/*.yaml``, schema ``schemas/course.schema.json``) describes the world
the simulator drives in and the map given to the robot:

- ``world``: extent ``xmin, ymin, xmax, ymax`` (m), optional ``enclose: MATERIAL`` for
  border walls;
- ``objects``: boxes (``center``, ``size`` = (width along x, height along y) before
  ``yaw``), circles (``center``, ``radius``; 32-segment polygons) and polylines (``points``,
  ``closed``), each with an ``id`` and a ``material``. Closed shapes are solid (the robot
  cannot start inside one); walls of a room around the robot are an open polyline whose
  last point repeats the first;
- ``robot``: ``variant`` (thesis | alternative), ``start`` {x, y, theta}, ``waypoints``,
  ``speed`` (m/s), optional description ``overrides``;
- ``prior`` (optional): the map given to the robot when it differs from the truth:
  ``moved`` (id + new center/yaw/points), ``removed`` (ids), ``added`` (objects).

All units are metres and radians. Every problem is a :class:`UserError` naming the file and
the field, e.g. ``course.yaml: field objects[2].radius: must be > 0``.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fastmap_cli.errors import UserError
from fastmap_cli.paths import COURSES_DIR, SCHEMAS_DIR

CIRCLE_SEGMENTS = 32
_HALF_PI = math.pi / 2.0


@dataclass(frozen=True)
class Material:
    """How a surface looks to the sensors.

    ``ir_max_range`` (m): beyond it the IR sensor does not see the surface (black: 0.30).
    ``specular``: a mirror-like surface (metal) for IR: seen only when the beam's incidence
    angle (from the surface normal) is below ``ir_specular_max_incidence`` (rad).
    ``sonar_specular_max_incidence`` (rad): beyond this incidence a sonar burst is reflected
    away (lost, or returned by multipath); pi/2 means never.
    """

    name: str
    ir_max_range: float = 0.80
    specular: bool = False
    ir_specular_max_incidence: float = _HALF_PI
    sonar_specular_max_incidence: float = _HALF_PI


BUILTIN_MATERIALS: dict[str, Material] = {
    m.name: m
    for m in (
        # Diffuse surfaces: sonar is reflected away only at grazing incidence.
        Material("wood", sonar_specular_max_incidence=math.radians(75.0)),
        Material("white_paper", sonar_specular_max_incidence=math.radians(75.0)),
        Material("plaster", sonar_specular_max_incidence=math.radians(75.0)),
        # Thesis 2.2.2: black objects become invisible to the IR sensor at about 30 cm.
        Material("black", ir_max_range=0.30, sonar_specular_max_incidence=math.radians(75.0)),
        # Metal bins: IR sees them only near perpendicular; sonar bounces off beyond ~25 deg.
        Material(
            "metal",
            specular=True,
            ir_specular_max_incidence=math.radians(12.0),
            sonar_specular_max_incidence=math.radians(25.0),
        ),
    )
}


@dataclass(frozen=True)
class CourseObject:
    """One object of a course. ``center``/``size``/``yaw`` for boxes, ``center``/``radius``
    for circles, ``points``/``closed`` for polylines (m, rad)."""

    id: str
    shape: str
    material: str
    center: tuple[float, float] | None = None
    size: tuple[float, float] | None = None
    yaw: float = 0.0
    radius: float | None = None
    points: tuple[tuple[float, float], ...] | None = None
    closed: bool = False

    @property
    def is_closed(self) -> bool:
        """True when the object encloses an area (boxes, circles, closed polylines)."""
        return self.shape in ("box", "circle") or self.closed

    def vertices(self) -> np.ndarray:
        """(P, 2) outline vertices; closed shapes do not repeat the first vertex."""
        if self.shape == "box":
            w, h = self.size
            local = np.array([[-w / 2, -h / 2], [w / 2, -h / 2], [w / 2, h / 2], [-w / 2, h / 2]])
            c, s = math.cos(self.yaw), math.sin(self.yaw)
            rot = np.array([[c, -s], [s, c]])
            return local @ rot.T + np.asarray(self.center)
        if self.shape == "circle":
            a = np.arange(CIRCLE_SEGMENTS) * (2.0 * math.pi / CIRCLE_SEGMENTS)
            return np.asarray(self.center) + self.radius * np.stack([np.cos(a), np.sin(a)], axis=1)
        return np.asarray(self.points, dtype=np.float64)

    def segments(self) -> np.ndarray:
        """(S, 4) outline segments [x0, y0, x1, y1]."""
        v = self.vertices()
        if self.is_closed:
            w = np.roll(v, -1, axis=0)
        else:
            v, w = v[:-1], v[1:]
        return np.concatenate([v, w], axis=1)

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """Bool mask (N,) of points (N, 2) strictly inside the area (False for open polylines)."""
        xy = np.atleast_2d(np.asarray(xy, dtype=np.float64))
        if not self.is_closed:
            return np.zeros(len(xy), dtype=bool)
        return _points_in_polygon(xy, self.vertices())

    def replaced(self, **changes) -> "CourseObject":
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """The object as it would appear in a course file."""
        d: dict = {"id": self.id, "shape": self.shape, "material": self.material}
        if self.shape == "box":
            d.update(center=list(self.center), size=list(self.size), yaw=self.yaw)
        elif self.shape == "circle":
            d.update(center=list(self.center), radius=self.radius)
        else:
            d.update(points=[list(p) for p in self.points], closed=self.closed)
        return d


@dataclass
class Raster:
    """A course drawn on a grid: index ``[iy, ix]``, row 0 at the bottom (y up).

    ``occupied``: cells crossed by an object's outline (the surfaces sensors can hit).
    ``inside``: cells whose centre is inside a closed object and that are not ``occupied``
    (never observable). ``origin`` = (x0, y0) of cell (0, 0)'s lower-left corner (m).
    """

    occupied: np.ndarray
    inside: np.ndarray
    origin: tuple[float, float]
    resolution: float

    @property
    def shape(self) -> tuple[int, int]:
        return self.occupied.shape


@dataclass
class Course:
    """A loaded, validated course. See the module docstring for the file format."""

    name: str
    world: tuple[float, float, float, float]
    start: tuple[float, float, float]
    waypoints: np.ndarray
    speed: float
    robot: dict
    objects: list[CourseObject]
    prior_objects: list[CourseObject]
    materials: list[Material]
    raw_text: bytes
    source: str = ""
    description: str = ""
    _material_index: dict[str, int] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        self._material_index = {m.name: i for i, m in enumerate(self.materials)}

    def material_index(self, name: str) -> int:
        return self._material_index[name]

    def material(self, name: str) -> Material:
        return self.materials[self._material_index[name]]

    def objects_of(self, which: str = "truth") -> list[CourseObject]:
        if which == "truth":
            return self.objects
        if which == "prior":
            return self.prior_objects
        raise ValueError(f"which must be 'truth' or 'prior', not {which!r}")

    def segments(self, which: str = "truth") -> tuple[np.ndarray, np.ndarray]:
        """All outline segments: ``(segs (M, 4) float64 [x0, y0, x1, y1], material_index (M,) int32)``."""
        segs, mats = [], []
        for obj in self.objects_of(which):
            s = obj.segments()
            segs.append(s)
            mats.append(np.full(len(s), self._material_index[obj.material], dtype=np.int32))
        if not segs:
            return np.zeros((0, 4), dtype=np.float64), np.zeros(0, dtype=np.int32)
        return np.ascontiguousarray(np.concatenate(segs), dtype=np.float64), np.concatenate(mats)

    def changed_objects(self) -> list[tuple[str, str, CourseObject | None, CourseObject | None]]:
        """How the prior differs from the truth: ``[(id, "moved"|"removed"|"added", truth, prior)]``."""
        return changes_between(self.objects, self.prior_objects)

    def material_table(self) -> dict[str, np.ndarray]:
        """Per-material parameter arrays (indexed by material_index) for numba kernels."""
        return {
            "ir_max_range": np.array([m.ir_max_range for m in self.materials], dtype=np.float64),
            "specular": np.array([m.specular for m in self.materials], dtype=np.bool_),
            "ir_specular_max_incidence": np.array([m.ir_specular_max_incidence for m in self.materials], dtype=np.float64),
            "sonar_specular_max_incidence": np.array(
                [m.sonar_specular_max_incidence for m in self.materials], dtype=np.float64
            ),
        }


# ----------------------------------------------------------------------------- loading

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
    from fastmap_cli.course_yaml import load_yaml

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


# ----------------------------------------------------------------------------- geometry


def _owner_of_segment(objects: list[CourseObject], k: int) -> CourseObject:
    n = 0
    for o in objects:
        n += len(o.segments())
        if k < n:
            return o
    raise IndexError(k)


def _point_segment_distance(p: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """Distances (M,) from point p (2,) to segments (M, 4)."""
    a, b = segs[:, :2], segs[:, 2:]
    ab = b - a
    denom = np.maximum((ab * ab).sum(axis=1), 1e-300)
    t = np.clip(((p - a) * ab).sum(axis=1) / denom, 0.0, 1.0)
    q = a + t[:, None] * ab
    return np.hypot(*(p - q).T)


def _points_in_polygon(xy: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd rule: mask (N,) of points (N, 2) inside polygon (P, 2) (vectorised over points)."""
    x, y = xy[:, 0][:, None], xy[:, 1][:, None]
    x0, y0 = poly[:, 0][None, :], poly[:, 1][None, :]
    x1, y1 = np.roll(poly[:, 0], -1)[None, :], np.roll(poly[:, 1], -1)[None, :]
    crosses = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return (crosses & (x < xc)).sum(axis=1) % 2 == 1


def rasterize(course: Course, resolution: float, which: str = "truth") -> Raster:
    """Draw the course's objects on a grid covering ``course.world`` (see :class:`Raster`)."""
    if not resolution > 0:
        raise UserError("--resolution", f"must be > 0 (got {resolution})")
    x0, y0, x1, y1 = course.world
    nx = int(math.ceil((x1 - x0) / resolution - 1e-9))
    ny = int(math.ceil((y1 - y0) / resolution - 1e-9))
    occupied = np.zeros((ny, nx), dtype=bool)
    inside = np.zeros((ny, nx), dtype=bool)
    objects = course.objects_of(which)
    segs, _ = course.segments(which)
    if len(segs):
        # Sample every segment densely (step res/8) and mark the cells the samples fall in.
        px, py = sample_segments(segs, resolution / 8.0)
        ix = np.clip(np.floor((px - x0) / resolution).astype(np.int64), 0, nx - 1)
        iy = np.clip(np.floor((py - y0) / resolution).astype(np.int64), 0, ny - 1)
        occupied[iy, ix] = True
    cx = x0 + (np.arange(nx) + 0.5) * resolution
    cy = y0 + (np.arange(ny) + 0.5) * resolution
    for obj in objects:
        if not obj.is_closed or obj.id == "world_border":
            continue
        v = obj.vertices()
        # Only test the cells of the object's bounding box.
        jx = np.nonzero((cx >= v[:, 0].min()) & (cx <= v[:, 0].max()))[0]
        jy = np.nonzero((cy >= v[:, 1].min()) & (cy <= v[:, 1].max()))[0]
        if len(jx) == 0 or len(jy) == 0:
            continue
        gx, gy = np.meshgrid(cx[jx], cy[jy])
        mask = _points_in_polygon(np.stack([gx.ravel(), gy.ravel()], axis=1), v).reshape(len(jy), len(jx))
        inside[np.ix_(jy, jx)] |= mask
    inside &= ~occupied
    return Raster(occupied=occupied, inside=inside, origin=(x0, y0), resolution=float(resolution))


def changes_between(truth_objects, prior_objects) -> list[tuple[str, str, CourseObject | None, CourseObject | None]]:
    """``[(id, "moved"|"removed"|"added", truth_obj, prior_obj)]`` of a prior against the truth."""
    truth = {o.id: o for o in truth_objects}
    prior = {o.id: o for o in prior_objects}
    out = []
    for oid, t in truth.items():
        p = prior.get(oid)
        if p is None:
            out.append((oid, "removed", t, None))
        elif p != t:
            out.append((oid, "moved", t, p))
    for oid, p in prior.items():
        if oid not in truth:
            out.append((oid, "added", None, p))
    return out


def sample_segments(segs: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Points along segments (M, 4) [x0, y0, x1, y1] at most ``step`` m apart, both ends included.

    Returns (px, py), each of shape (P,), segment by segment.
    """
    length = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1])
    n = np.maximum(2, np.ceil(length / step).astype(np.int64) + 1)
    idx = np.repeat(np.arange(len(segs)), n)
    starts = np.concatenate([[0], np.cumsum(n)[:-1]])
    t = (np.arange(n.sum()) - np.repeat(starts, n)) / np.repeat(n - 1, n)
    px = segs[idx, 0] + t * (segs[idx, 2] - segs[idx, 0])
    py = segs[idx, 1] + t * (segs[idx, 3] - segs[idx, 1])
    return px, py

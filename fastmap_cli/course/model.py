"""The course data model: :class:`Course`, :class:`CourseObject` and :class:`Material`.

Also the built-in materials (:data:`BUILTIN_MATERIALS`) and the number of segments a circle
is drawn with (:data:`CIRCLE_SEGMENTS`). Building these from a file is
:mod:`fastmap_cli.course.loading`'s job; the file format is described in :mod:`fastmap_cli.course`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from fastmap_cli.course.geometry import _points_in_polygon, changes_between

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
class Course:
    """A loaded, validated course. See :mod:`fastmap_cli.course` for the file format."""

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

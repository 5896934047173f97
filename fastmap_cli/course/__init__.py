"""Course files: the model, loading/validation, and geometry/rasterisation of a course.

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

Modules (import from here; this package re-exports their public names):

- :mod:`.model`: the data model (:class:`Course`, :class:`CourseObject`, :class:`Material`,
  the built-in materials);
- :mod:`.loading`: finding, reading and validating a course file (:func:`course_path`,
  :func:`load_course`, :func:`parse_course`, the JSON-schema check and the geometric checks);
- :mod:`.yaml_loader`: the safe YAML loader that course files are read with;
- :mod:`.geometry`: point/segment helpers, :func:`sample_segments`, :func:`changes_between`,
  and :func:`rasterize` with its result :class:`Raster`.
"""

from fastmap_cli.course.geometry import Raster, changes_between, rasterize, sample_segments
from fastmap_cli.course.loading import COURSES_DIR, MAX_DRIVE_S, MAX_WORLD_M, course_path, load_course, parse_course
from fastmap_cli.course.model import BUILTIN_MATERIALS, CIRCLE_SEGMENTS, Course, CourseObject, Material

__all__ = [
    "BUILTIN_MATERIALS",
    "CIRCLE_SEGMENTS",
    "COURSES_DIR",  # fastmap_cli.paths.COURSES_DIR, imported from here by slam/benches/accuracy.py
    "MAX_DRIVE_S",
    "MAX_WORLD_M",
    "Course",
    "CourseObject",
    "Material",
    "Raster",
    "changes_between",
    "course_path",
    "load_course",
    "parse_course",
    "rasterize",
    "sample_segments",
]

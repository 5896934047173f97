"""Course files: bundled courses load, geometry and rasterisation are right, bad files fail on one line."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import yaml

from fastmap_cli.course import CIRCLE_SEGMENTS, load_course, parse_course, rasterize
from fastmap_cli.errors import UserError
from fastmap_cli.paths import COURSES_DIR
from fastmap_cli.robot_description import sensors_of_kind

BUNDLED = sorted(p.stem for p in COURSES_DIR.glob("*.yaml"))


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_courses_load(name):
    c = load_course(COURSES_DIR / f"{name}.yaml")
    segs, mats = c.segments()
    assert segs.shape[1] == 4 and segs.dtype == np.float64
    assert mats.shape == (len(segs),) and mats.dtype == np.int32
    assert mats.max() < len(c.materials)
    x0, y0, x1, y1 = c.world
    assert (segs[:, [0, 2]] >= x0).all() and (segs[:, [0, 2]] <= x1).all()
    assert (segs[:, [1, 3]] >= y0).all() and (segs[:, [1, 3]] <= y1).all()
    assert c.waypoints.ndim == 2 and c.waypoints.shape[1] == 2
    assert c.raw_text == (COURSES_DIR / f"{name}.yaml").read_bytes()


def test_thesis_courses_are_there():
    for name in ("assault", "alternative", "assault_misplaced_bin"):
        assert name in BUNDLED


def test_assault_course_matches_the_thesis_text():
    c = load_course(COURSES_DIR / "assault.yaml")
    objs = {o.id: o for o in c.objects}
    cabinets = [o for o in c.objects if o.id.startswith("cabinet")]
    assert len(cabinets) == 3
    for cab in cabinets:
        assert sorted(cab.size) == pytest.approx([0.45, 2.40])
    left, right = objs["cabinet_left"], objs["cabinet_right"]
    gap = (right.center[0] - right.size[0] / 2) - (left.center[0] + left.size[0] / 2)
    assert gap == pytest.approx(1.70)
    assert objs["round_bin"].radius * 2 == pytest.approx(0.26)
    assert sorted(objs["rect_bin"].size) == pytest.approx([0.22, 0.30])
    assert objs["hatstand"].radius * 2 == pytest.approx(0.025)
    assert c.material(objs["round_bin"].material).specular
    assert c.speed == pytest.approx(0.2)
    assert c.world[2] - c.world[0] <= 15 and c.world[3] - c.world[1] <= 15


def test_alternative_course_has_the_four_ir_robot():
    c = load_course(COURSES_DIR / "alternative.yaml")
    yaws = sorted(round(math.degrees(s["yaw"])) % 360 for s in sensors_of_kind(c.robot, "ir"))
    assert yaws == [30, 90, 270, 330]
    assert [o.id for o in c.objects if o.id.endswith("_bin")] == ["round_bin"]


def test_misplaced_bin_prior():
    c = load_course(COURSES_DIR / "assault_misplaced_bin.yaml")
    changes = c.changed_objects()
    assert [(oid, kind) for oid, kind, _, _ in changes] == [("round_bin", "moved")]
    _, _, truth, prior = changes[0]
    assert truth.center != prior.center and truth.radius == prior.radius
    assert not np.array_equal(c.segments("truth")[0], c.segments("prior")[0])
    assert load_course(COURSES_DIR / "assault.yaml").changed_objects() == []


def test_circle_is_32_segments_on_the_circle():
    c = parse_course(_doc_text(objects=[{"id": "c", "shape": "circle", "material": "metal",
                                        "center": [2.0, 2.0], "radius": 0.5}]))
    segs, _ = c.segments()
    assert len(segs) == CIRCLE_SEGMENTS
    r = np.hypot(segs[:, 0] - 2.0, segs[:, 1] - 2.0)
    assert r == pytest.approx(0.5)
    assert np.allclose(segs[:, 2:], np.roll(segs[:, :2], -1, axis=0))


def test_box_yaw_rotates_counter_clockwise():
    c = parse_course(_doc_text(objects=[{"id": "b", "shape": "box", "material": "wood",
                                        "center": [2.0, 2.0], "size": [1.0, 0.2], "yaw": math.pi / 2}]))
    v = c.objects[0].vertices()
    assert v[:, 0].max() - v[:, 0].min() == pytest.approx(0.2)
    assert v[:, 1].max() - v[:, 1].min() == pytest.approx(1.0)


def test_rasterize_marks_the_right_cells():
    # A box from x 1.0..1.5, y 2.0..2.4 on a 0.1 m grid with origin (0, 0).
    c = parse_course(_doc_text(objects=[{"id": "b", "shape": "box", "material": "wood",
                                        "center": [1.25, 2.2], "size": [0.5, 0.4]}]))
    r = rasterize(c, 0.1)
    assert r.origin == (0.0, 0.0) and r.occupied.shape == (40, 40)
    iy, ix = np.nonzero(r.occupied)
    # Outline cells: x from the cell holding 1.0 to the one holding 1.5 (boundary points
    # on a cell edge belong to the cell above/right), same for y.
    assert ix.min() == 10 and ix.max() == 15 and iy.min() == 20 and iy.max() == 24
    assert r.occupied[20, 12] and r.occupied[24, 12] and not r.occupied[22, 12]
    assert r.inside[22, 12] and r.inside[22, 13]
    assert not (r.inside & r.occupied).any()
    assert not r.occupied[5, 5] and not r.inside[5, 5]


def test_load_by_bare_name_and_from_attachment_bytes():
    a = load_course("assault")
    b = parse_course(a.raw_text, "course.yaml")
    assert np.array_equal(a.segments()[0], b.segments()[0])
    assert b.source == "course.yaml"


def _doc(**changes) -> dict:
    doc = {
        "name": "t",
        "world": {"xmin": 0.0, "ymin": 0.0, "xmax": 4.0, "ymax": 4.0},
        "objects": [],
        "robot": {"start": {"x": 0.5, "y": 0.5, "theta": 0.0}, "waypoints": [[3.0, 0.5]], "speed": 0.2},
    }
    doc.update(changes)
    return doc


def _doc_text(**changes) -> str:
    return yaml.safe_dump(_doc(**changes))


_ASSAULT = yaml.safe_load((COURSES_DIR / "assault.yaml").read_text())


def _set(path, value):
    def mod(d):
        node = d
        for k in path[:-1]:
            node = node[k]
        if value is _DELETE:
            del node[path[-1]]
        else:
            node[path[-1]] = value
    return mod


_DELETE = object()


@pytest.mark.parametrize(
    "mod, expected",
    [
        (_set(("objects", 4, "radius"), -0.1), "field objects[4].radius: must be > 0"),
        (_set(("objects", 4, "radius"), _DELETE), "field objects[4].radius: missing"),
        (_set(("objects", 4, "radius"), "big"), "field objects[4].radius: must be a number"),
        (_set(("objects", 4, "material"), "glass"), "field objects[4].material: unknown material 'glass'"),
        (_set(("objects", 4, "shape"), "blob"), "field objects[4].shape: must be one of"),
        (_set(("objects", 4, "size"), [1, 1]), "field objects[4].size: not a field"),
        (_set(("world",), _DELETE), "field world: missing"),
        (_set(("robot", "start", "theta"), _DELETE), "field robot.start.theta: missing"),
        (_set(("robot", "start", "x"), "east"), "field robot.start.x: must be a number"),
        (_set(("robot", "start"), {"x": 1.5, "y": 1.0, "theta": 0.0}), "field robot.start: the start pose (1.5, 1) is inside object 'cabinet_left'"),
        (_set(("robot", "start"), {"x": 1.9, "y": 1.0, "theta": 0.0}), "field robot.start: the robot (radius 0.2 m) at the start pose (1.9, 1) overlaps object 'cabinet_left'"),
        (_set(("robot", "waypoints", 1), [7.0, 1.0]), "field robot.waypoints[1]: waypoint 1 (7, 1) is outside the world"),
        (_set(("robot", "speed"), 0), "field robot.speed: must be >= 0.02"),
        (_set(("objects", 1, "id"), "cabinet_left"), "field objects[1].id: duplicate id 'cabinet_left'"),
        (_set(("objects", 0, "center"), [0.1, 1.7]), "field objects[0]: object 'cabinet_left' reaches outside the world"),
        (_set(("prior",), {"moved": [{"id": "nope", "center": [1, 1]}]}), "field prior.moved[0].id: no object 'nope'"),
        (_set(("prior",), {"removed": ["nope"]}), "field prior.removed[0]: no object 'nope'"),
        (_set(("colour",), "red"), "field colour: unknown field"),
        (_set(("world", "xmax"), -1.0), "field world.xmax: must be > world.xmin"),
    ],
)
def test_bad_course_gives_one_line_naming_file_and_field(tmp_path, mod, expected):
    doc = copy.deepcopy(_ASSAULT)
    mod(doc)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(UserError) as info:
        load_course(path)
    line = info.value.one_line()
    assert "\n" not in line
    assert line.startswith(f"{path}: ")
    assert expected in line


@pytest.mark.parametrize("text, expected", [
    ("name: [", "not valid YAML at line"),
    ("- just a list", "must be a YAML mapping"),
    (b"\xff\xfe\x00", "not a text file"),
])
def test_unparseable_course(tmp_path, text, expected):
    path = tmp_path / "bad.yaml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(UserError, match="bad.yaml") as info:
        load_course(path)
    assert expected in info.value.one_line()


def test_missing_course_file(tmp_path):
    with pytest.raises(UserError, match="no such course file"):
        load_course(tmp_path / "nope.yaml")

"""The benchmark courses of issue 13 (long_loop, rooms, cluttered) and the simulator's facts and warnings."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from fastmap_cli.cli import main
from fastmap_cli.course import load_course
from fastmap_cli.devices.sim.run import FAR_WARN_M, SIM_FACTS_SCHEMA, run_sim, sim_warnings
from fastmap_cli.errors import UserError
from fastmap_cli.log import LogReader, validate_message
from fastmap_cli.paths import COURSES_DIR
from fastmap_cli.slam.evaluation.sim_facts import sim_facts

NEW_COURSES = ("long_loop", "rooms", "cluttered")
BUNDLED = ("assault", "alternative", "assault_misplaced_bin", "corridor")


def planned_length(course) -> float:
    pts = np.vstack([np.asarray(course.start[:2])[None, :], course.waypoints])
    return float(np.hypot(*np.diff(pts, axis=0).T).sum())


def truth_path(path):
    poses = LogReader(path).read_topic("/truth/pose")
    xy = np.array([[m["x"], m["y"]] for _, m in poses])
    return xy, poses[-1][1]["t"]


def run_cli(args, capsys):
    with pytest.raises(SystemExit) as info:
        main(args)
    out = capsys.readouterr()
    return info.value.code, out.err


@pytest.mark.parametrize("name", NEW_COURSES)
def test_new_course_loads_and_keeps_the_robot_clear_of_objects(name):
    course = load_course(COURSES_DIR / f"{name}.yaml")   # schema + geometry checks
    assert course.name == name
    x0, y0, x1, y1 = course.world
    assert x1 - x0 <= 14.0 and y1 - y0 <= 14.0
    # Every point of the planned path is >= 0.35 m (plus the robot radius) from every object.
    segs, _ = course.segments("truth")
    pts = np.vstack([np.asarray(course.start[:2])[None, :], course.waypoints])
    samples = np.concatenate([np.linspace(a, b, 50) for a, b in zip(pts[:-1], pts[1:])])
    a, b = segs[:, None, :2], segs[:, None, 2:]
    ab = b - a
    t = np.clip(((samples[None] - a) * ab).sum(-1) / (ab * ab).sum(-1), 0.0, 1.0)
    gap = np.hypot(*(a + t[..., None] * ab - samples[None]).transpose(2, 0, 1)).min()
    assert gap >= course.robot["radius"] + 0.30 - 1e-9   # doors: 0.30 m each side of a 1.0 m door
    if name != "rooms":
        assert gap >= course.robot["radius"] + 0.35 - 1e-9


def test_long_loop_is_long_and_ends_at_the_start():
    course = load_course(COURSES_DIR / "long_loop.yaml")
    length = planned_length(course)
    assert length >= 40.0
    assert length / course.speed >= 180.0
    assert math.dist(course.start[:2], course.waypoints[-1]) < 0.05


def test_rooms_path_visits_four_rooms_through_the_doors():
    course = load_course(COURSES_DIR / "rooms.yaml")
    quadrants = {(x > 4.5, y > 3.5) for x, y in course.waypoints}
    assert len(quadrants) == 4
    assert math.dist(course.start[:2], course.waypoints[-1]) < 0.05


def test_cluttered_prior_has_removed_added_and_moved_objects_of_several_materials():
    course = load_course(COURSES_DIR / "cluttered.yaml")
    changes = course.changed_objects()
    kinds = {kind for _, kind, _, _ in changes}
    assert kinds == {"moved", "removed", "added"}
    materials = {(truth or prior).material for _, _, truth, prior in changes}
    assert len(materials) >= 3
    assert len({o.material for o in course.objects}) >= 4


@pytest.mark.parametrize("name", NEW_COURSES)
def test_new_course_drives_without_collisions_steering_on_truth(tmp_path, name):
    out = tmp_path / "run.mcap"
    summary = run_sim(name, out, seed=1, progress=None, steer="truth")
    facts = LogReader(out).metadata["sim"]
    validate_message(SIM_FACTS_SCHEMA, facts)
    assert facts["collision_steps"] == 0 and facts["pinned_seconds"] == 0.0
    assert facts["final_waypoint_distance_m"] < 0.2
    assert summary["finished"] and summary["warnings"] == []
    assert LogReader(out).metadata["source"]["steer"] == "truth"
    xy, duration = truth_path(out)
    length = float(np.hypot(*np.diff(xy, axis=0).T).sum())
    course = load_course(COURSES_DIR / f"{name}.yaml")
    assert length == pytest.approx(planned_length(course), rel=0.05)
    if name == "long_loop":
        assert length >= 40.0 and duration >= 180.0
        assert math.dist(xy[0], xy[-1]) < 0.2


WALL_COURSE = {
    "name": "into_the_wall",
    "world": {"xmin": 0.0, "ymin": 0.0, "xmax": 3.0, "ymax": 4.0},
    "objects": [{"id": "wall", "shape": "polyline", "material": "plaster", "points": [[0.2, 2.0], [2.8, 2.0]]}],
    "robot": {"start": {"x": 1.5, "y": 0.5, "theta": 1.5707963}, "speed": 0.2, "waypoints": [[1.5, 3.2]]},
}


def test_pinned_and_far_warnings_fire_on_a_course_that_drives_into_a_wall(tmp_path, capsys):
    course = tmp_path / "into_the_wall.yaml"
    course.write_text(yaml.safe_dump(WALL_COURSE))
    out = tmp_path / "wall.mcap"
    code, err = run_cli(["sim", str(course), "-o", str(out), "--seed", "1", "--steer", "truth"], capsys)
    assert code == 0, err
    lines = [ln for ln in err.splitlines() if ln.startswith("sim: warning: ")]
    assert len(lines) == 2, err
    assert "pinned against an object" in lines[0] and "collision steps" in lines[0]
    assert "from its last waypoint" in lines[1]
    md = LogReader(out).metadata
    facts = md["sim"]
    validate_message(SIM_FACTS_SCHEMA, facts)
    assert facts["collision_steps"] > 100 and facts["pinned_seconds"] > 1.0
    assert facts["first_collision_t"] == pytest.approx((2.0 - 0.2 - 0.5) / 0.2, abs=0.5)
    # The robot stops at the wall: its disc touches y = 2.0, 1.4 m short of the waypoint.
    xy, _ = truth_path(out)
    assert xy[-1][1] == pytest.approx(2.0 - 0.2, abs=0.02)
    assert facts["final_waypoint_distance_m"] == pytest.approx(math.dist(xy[-1], (1.5, 3.2)), abs=1e-5)
    m = sim_facts(md)
    assert m["sim_pinned"] is True and m["sim_far_from_goal"] is True
    assert m["sim_collision_steps"] == facts["collision_steps"]
    assert m["sim_pinned_seconds"] == facts["pinned_seconds"]
    assert m["sim_final_waypoint_distance_m"] == facts["final_waypoint_distance_m"]


@pytest.mark.parametrize("name", BUNDLED)
def test_warnings_stay_quiet_on_the_bundled_courses(tmp_path, capsys, name):
    out = tmp_path / "run.mcap"
    code, err = run_cli(["sim", name, "-o", str(out), "--seed", "0"], capsys)
    assert code == 0, err
    assert "sim: warning" not in err
    facts = LogReader(out).metadata["sim"]
    assert facts["collision_steps"] == 0
    xy, _ = truth_path(out)
    goal = load_course(COURSES_DIR / f"{name}.yaml").waypoints[-1]
    assert facts["final_waypoint_distance_m"] == pytest.approx(math.dist(xy[-1], goal), abs=1e-5)
    assert facts["final_waypoint_distance_m"] < FAR_WARN_M
    assert sim_facts(LogReader(out).metadata)["sim_pinned"] is False


def test_far_warning_threshold_and_duration_cut():
    facts = {"collision_steps": 0, "pinned_seconds": 0.0, "first_collision_t": None,
             "final_waypoint_distance_m": FAR_WARN_M - 0.01, "waypoints_reached": 1, "waypoints": 1}
    assert sim_warnings(facts) == []
    facts["final_waypoint_distance_m"] = FAR_WARN_M + 0.01
    (line,) = sim_warnings(facts)
    assert line.startswith("sim: warning: the robot ended 0.51 m from its last waypoint")
    assert sim_warnings(facts, cut_by_duration=True) == []


def test_sim_facts_of_logs_without_a_sim_record():
    assert sim_facts({"source": {"kind": "robot"}}) == {}
    assert sim_facts({}) == {}
    m = sim_facts({"sim": {"collision_steps": 3, "pinned_seconds": "x", "final_waypoint_distance_m": 0.7}})
    assert m["sim_collision_steps"] == 3 and m["sim_pinned_seconds"] is None and m["sim_pinned"] is None
    assert m["sim_far_from_goal"] is True


def test_steer_must_be_known(tmp_path):
    with pytest.raises(UserError, match="--steer"):
        run_sim("corridor", tmp_path / "x.mcap", steer="compass", progress=None)

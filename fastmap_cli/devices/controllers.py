"""Controllers for the record loop: the thesis's "Go To Target" trail follower (appendix C.1).

The robot has no wheel encoders, so a controller only knows the pose that dead reckoning
from the commanded velocities gives (:class:`DeadReckoning`, kept by the record loop). A
controller offers ``start_pose`` and ``command(t, pose_estimate) -> (vx, vy, omega)`` body
velocity (m/s, m/s, rad/s) or ``None`` when it is finished.
"""

from __future__ import annotations

import math

import numpy as np

from fastmap_cli.kinematics import integrate_pose, wrap_angle


class DeadReckoning:
    """The pose obtained by integrating the commanded body velocities over time."""

    def __init__(self, start_pose=(0.0, 0.0, 0.0), t: float = 0.0):
        self.pose = np.array(start_pose, dtype=np.float64)
        self.velocity = np.zeros(3)
        self.t = float(t)

    def advance(self, t: float) -> np.ndarray:
        """Integrate the current velocity up to time ``t`` (s); returns the pose (3,)."""
        if t > self.t:
            self.pose = integrate_pose(self.pose, self.velocity, t - self.t)
            self.t = float(t)
        return self.pose

    def set_velocity(self, velocity, t: float) -> None:
        self.advance(t)
        self.velocity = np.asarray(velocity, dtype=np.float64)


class GoToTarget:
    """Drive to each waypoint in turn, holonomically, keeping the heading.

    Each command heads straight for the current waypoint at ``speed`` (m/s), slowing down so
    that one ``motion_tick`` does not overshoot it; a waypoint counts as reached within
    ``tolerance`` (m) of the estimated pose. The heading is held at ``heading`` (rad, default
    the start heading) with a proportional gain ``k_heading`` (1/s), limited to ``max_omega``.
    """

    def __init__(self, waypoints, speed: float, *, start_pose, tolerance: float = 0.05,
                 motion_tick: float = 0.3, heading: float | None = None, k_heading: float = 1.0,
                 max_omega: float = 0.5):
        self.waypoints = np.asarray(waypoints, dtype=np.float64).reshape(-1, 2)
        if len(self.waypoints) == 0:
            raise ValueError("GoToTarget needs at least one waypoint")
        if not speed > 0:
            raise ValueError("speed must be > 0")
        self.speed = float(speed)
        self.start_pose = tuple(float(v) for v in start_pose)
        self.tolerance = float(tolerance)
        self.motion_tick = float(motion_tick)
        self.heading = self.start_pose[2] if heading is None else float(heading)
        self.k_heading = float(k_heading)
        self.max_omega = float(max_omega)
        self.index = 0

    @property
    def finished(self) -> bool:
        return self.index >= len(self.waypoints)

    def command(self, t: float, pose_estimate) -> tuple[float, float, float] | None:
        x, y, th = (float(v) for v in pose_estimate)
        while self.index < len(self.waypoints):
            dx, dy = self.waypoints[self.index] - (x, y)
            dist = math.hypot(dx, dy)
            if dist > self.tolerance:
                break
            self.index += 1
        else:
            return None
        v = min(self.speed, dist / self.motion_tick)
        wx, wy = v * dx / dist, v * dy / dist
        c, s = math.cos(th), math.sin(th)
        err = wrap_angle(self.heading - th)
        omega = max(-self.max_omega, min(self.max_omega, self.k_heading * err))
        return (c * wx + s * wy, -s * wx + c * wy, omega)


def course_controller(course, *, tolerance: float = 0.05) -> GoToTarget:
    """The waypoint follower for a course's start pose, waypoints and speed."""
    return GoToTarget(course.waypoints, course.speed, start_pose=course.start, tolerance=tolerance,
                      motion_tick=course.robot["timing"]["motion_tick"])


def course_time_limit(course) -> float:
    """A generous bound (s) on the time the course takes: 3 x path length / speed + 30 s."""
    pts = np.vstack([np.asarray(course.start[:2])[None, :], course.waypoints])
    length = float(np.hypot(*np.diff(pts, axis=0).T).sum())
    return 3.0 * length / course.speed + 30.0

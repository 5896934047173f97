"""The simulated robot: the source interface of docs/internals.md over the numba world model.

Its clock is virtual: :meth:`SimulatedRobot.wait_until` advances the physics to ``t``
instantly, so a run goes as fast as the kernels allow. Randomness comes from three seeded
streams (motion, IR, sonar): same course, parameters and seed give the same readings.
"""

from __future__ import annotations

import math

import numpy as np

from fastmap_cli.course import Course
from fastmap_cli.devices.sim import params as P
from fastmap_cli.devices.sim.geometry import build_groups
from fastmap_cli.devices.sim.ir_model import read_all as ir_read_all
from fastmap_cli.devices.sim.motion import executed_velocity
from fastmap_cli.devices.sim.physics import advance
from fastmap_cli.devices.sim.poses import new_history, push
from fastmap_cli.devices.sim.rng import new_state, uniform
from fastmap_cli.kinematics import pots_to_body_velocity
from fastmap_cli.robot_description import sensor_mounts

STREAM_MOTION, STREAM_IR, STREAM_SONAR = 1, 2, 3
# The sonar board fires its first sonar 1 ms into the run, so that sample_t = 0 (with ticks 0)
# unambiguously means "no reading yet".
FIRST_FIRING_S = 0.001


class SimulatedRobot:
    """A simulated thesis robot on ``course`` (truth objects), started at ``course.start``."""

    def __init__(self, course: Course, params: P.SimParams | None = None, seed: int = 0):
        self.course = course
        self.params = params or P.SimParams()
        self.params.validate()
        self.seed = int(seed)
        self.description = course.robot
        d = self.description
        segs, mats = course.segments("truth")
        self._segs = segs
        self._mats = mats.astype(np.int64)
        self._groups = build_groups(course.objects_of("truth"))
        tab = course.material_table()
        self._mtab = np.stack([tab["ir_max_range"], tab["specular"].astype(np.float64),
                               tab["ir_specular_max_incidence"], tab["sonar_specular_max_incidence"]], axis=1)
        self._ir_mounts = sensor_mounts(d, "ir")
        self._us_mounts = sensor_mounts(d, "sonar")
        self._ir_p = P.pack_ir(self.params.ir)
        self._us_p = P.pack_sonar(self.params.sonar)
        self._mo_p = P.pack_motion(self.params.motion, d["wheels"]["base_radius"], d.get("radius", 0.2))
        self._rng_motion = new_state(self.seed, STREAM_MOTION)
        self._rng_ir = new_state(self.seed, STREAM_IR)
        self._rng_us = new_state(self.seed, STREAM_SONAR)
        # Each IR sensor refreshes on its own 25 Hz phase.
        self._ir_phase = np.array([uniform(self._rng_ir) * self.params.ir.refresh_period
                                   for _ in range(len(self._ir_mounts))], dtype=np.float64)
        self._clock = np.array([0.0, 0.0, 0.0, -1.0])
        self._pose = np.array(course.start, dtype=np.float64)
        self._vel = np.zeros(3)
        self._hist = new_history(256)
        # The board has been polling before the run started; the robot stood at the start.
        push(self._hist, -1.0, *self._pose)
        push(self._hist, 0.0, *self._pose)
        n_us = len(self._us_mounts)
        self._board = np.array([FIRST_FIRING_S, 0.0, -1.0])
        self._cur = np.zeros((n_us, 2))
        self._pend = np.zeros((n_us, 3))
        self._pend[:, 2] = math.inf
        self._ir_out = np.zeros(len(self._ir_mounts), dtype=np.int64)
        self._pots = (0x40, 0x40, 0x40)
        self._velocity_of_pots: dict[tuple, np.ndarray] = {}
        self.closed = False

    # -- source interface -------------------------------------------------------------
    def clock(self) -> float:
        return float(self._clock[0])

    def wait_until(self, t: float) -> None:
        """Advance the simulated world to time ``t`` (s) at once."""
        if t > self._clock[0]:
            advance(float(t), self._clock, self._pose, self._vel, self._hist, self._board, self._cur,
                    self._pend, self._us_mounts, self._segs, self._groups, self._mats, self._mtab, self._mo_p,
                    self._us_p, self._rng_us)

    def set_pots(self, pots) -> None:
        """Command pot codes (0..127); the robot drives them with this command's motion error."""
        codes = tuple(int(c) for c in pots)
        if len(codes) != 3 or not all(0 <= c <= 127 for c in codes):
            raise ValueError(f"pot codes must be three ints 0..127, got {pots!r}")
        self._pots = codes
        v = self._velocity_of_pots.get(codes)
        if v is None:
            v = self._velocity_of_pots[codes] = pots_to_body_velocity(codes, self.description)
        if not v.any():
            self._vel[:] = 0.0
            return
        executed_velocity(float(v[0]), float(v[1]), float(v[2]), self._mo_p, self._rng_motion, self._vel)

    def stop(self) -> None:
        self.set_pots((0x40, 0x40, 0x40))

    def read_ir(self) -> tuple[float, list[int]]:
        t = float(self._clock[0])
        ir_read_all(t, self._hist, self._ir_mounts, self._ir_phase, self._segs, self._groups, self._mats, self._mtab,
                    self._ir_p, self._rng_ir, self._ir_out)
        return t, self._ir_out.tolist()

    def read_us(self) -> tuple[float, list[int], list[float]]:
        """Latest completed reading of each sonar; ticks 0 with sample_t 0.0 = no reading yet."""
        t = float(self._clock[0])
        ticks = self._cur[:, 0].astype(np.int64).tolist()
        return t, ticks, [round(x, 9) for x in self._cur[:, 1].tolist()]

    def truth(self) -> tuple[float, float, float]:
        return float(self._pose[0]), float(self._pose[1]), float(self._pose[2])

    def close(self) -> None:
        self._vel[:] = 0.0
        self.closed = True

    # -- extras for tests and reports -------------------------------------------------
    @property
    def collisions(self) -> int:
        """Number of motion substeps refused because the robot would have hit an object."""
        return int(self._clock[1])

    @property
    def pinned_seconds(self) -> float:
        """Simulated seconds of the refused substeps: how long the robot was pinned against objects."""
        return float(self._clock[2])

    @property
    def first_collision_t(self) -> float | None:
        """Simulated time (s) of the first refused substep, None if there was none."""
        return float(self._clock[3]) if self._clock[1] > 0 else None

    @property
    def pots(self) -> tuple[int, int, int]:
        return self._pots

    def set_pose(self, x: float, y: float, theta: float) -> None:
        """Place the robot (tests): the pose history restarts at the current time."""
        self._pose[:] = (x, y, theta)
        self._hist[:] = 0.0
        t = float(self._clock[0])
        push(self._hist, t - 1.0, x, y, theta)
        push(self._hist, t, x, y, theta)

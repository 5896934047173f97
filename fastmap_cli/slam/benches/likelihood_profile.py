"""How the readings' likelihood against the prior map varies around the true path.

A diagnostic of the sensor model, apart from the filter: every iteration's readings are scored
at the true poses of their slots (a simulator log's ``/truth/pose``), moved by the same offset
in the robot's frame (forward, left, or turned), against the map the filter starts from (the
prior; nothing is written). Summed over the log, a model without bias peaks at offset 0; a
peak elsewhere is where the readings pull every particle, whatever the motion model does.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from fastmap_cli.slam.benches.truth_map import true_iterations
from fastmap_cli.slam.models import observation as ob

AXES = ("forward", "left", "turn")


def shifted(poses: np.ndarray, axis: str, offsets: np.ndarray) -> np.ndarray:
    """(K, S, 3) copies of poses (S, 3), copy k moved by ``offsets[k]`` along ``axis``: m forward
    or left in each pose's own frame, or rad turned."""
    out = np.repeat(poses[None], len(offsets), axis=0)
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    o = np.asarray(offsets, np.float64)[:, None]
    if axis == "forward":
        out[:, :, 0] += o * c
        out[:, :, 1] += o * s
    elif axis == "left":
        out[:, :, 0] -= o * s
        out[:, :, 1] += o * c
    elif axis == "turn":
        out[:, :, 2] += o
    else:
        raise ValueError(f"axis must be one of {AXES}, got {axis!r}")
    return out


def truth_profiles(job, dpmap, offsets: dict[str, np.ndarray], write: bool = False) -> dict[str, np.ndarray]:
    """Summed log-likelihood (K,) of the job's readings per offset, per axis of ``offsets``
    (``{axis: (K,) offsets}``), at the true slot poses scored against ``dpmap`` (a fresh map:
    the prior only). ``job``: an omni job of a log with ``/truth/pose``.

    ``write``: after scoring an iteration, write its readings at the true poses (every particle
    inherits them), so that each iteration is scored against the map of the true path so far:
    the filter's situation without a prior, had it kept the true path."""
    total = {axis: np.zeros(len(v)) for axis, v in offsets.items()}
    for it, true_slots in true_iterations(job, "the profile"):
        for axis, v in offsets.items():
            loglik, _, _ = dpmap.evaluate(shifted(true_slots, axis, v), it.beams, np.zeros(len(v), np.int64))
            total[axis] += loglik
        if write:
            dpmap.write_path(true_slots[None], [it.beams])
    return total


def peak(offsets: np.ndarray, profile: np.ndarray) -> tuple[float, float]:
    """(offset of the profile's maximum, how far below it the profile is at offset 0)."""
    k = int(np.argmax(profile))
    at0 = float(np.interp(0.0, offsets, profile))
    return float(offsets[k]), float(profile[k] - at0)


def sensors(job) -> list[tuple[int, float]]:
    """The job's sensors as (beam kind: 0 line, 1 fan; mount yaw rad), in order."""
    rows = [it.beams[:, [ob.B_KIND, ob.B_YAW]] for it in job.iterations if len(it.beams)]
    if not rows:
        return []
    keys = np.unique(np.round(np.concatenate(rows), 6), axis=0)
    return [(int(k), float(y)) for k, y in keys]


def one_sensor(job, kind: int, yaw: float):
    """A copy of ``job`` whose iterations keep only the readings of one sensor (``sensors``)."""
    def keep(b):
        return b[(b[:, ob.B_KIND] == kind) & (np.round(b[:, ob.B_YAW], 6) == round(yaw, 6))]
    its = [dataclasses.replace(it, beams=keep(it.beams)) for it in job.iterations]
    return dataclasses.replace(job, iterations=its)

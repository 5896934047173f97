"""How good a SLAM result is: trajectory errors and map scores against the truth.

- ATE: RMS position error (m) of a trajectory against the true poses at the same times,
  both starting in the same frame (the estimate is moved rigidly so that its first pose
  equals the true first pose when they differ).
- Map: occupied cells (occupancy >= threshold) against the rasterised true course, over
  the cells within ``range_m`` of the true path, with a one-cell tolerance: precision is
  the share of mapped occupied cells with a true outline cell within one cell, recall the
  share of true outline cells with a mapped occupied cell within one cell.
- Changed objects (a prior that differs from the truth): an object present in the prior
  but not at that place in the truth is *erased* when most of its outline cells (away from
  true outlines) are no longer occupied; an object of the truth missing from the prior is
  *detected* when enough of its outline is mapped occupied.
"""

from __future__ import annotations

import math

import numpy as np

from fastmap_cli.course import changes_between, sample_segments  # noqa: F401  (changes_between: used as metrics.changes_between)
from fastmap_cli.kinematics import wrap_angle
from fastmap_cli.slam.sharedmap.dpmap import GridGeometry


def interpolate_poses(t_query: np.ndarray, t: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """Poses (K, 3) at times t_query by linear interpolation (angles unwrapped)."""
    th = np.unwrap(poses[:, 2])
    out = np.empty((len(t_query), 3))
    out[:, 0] = np.interp(t_query, t, poses[:, 0])
    out[:, 1] = np.interp(t_query, t, poses[:, 1])
    out[:, 2] = np.interp(t_query, t, th)
    return out


def align_start(est: np.ndarray, start_true: np.ndarray) -> np.ndarray:
    """Move trajectory ``est`` (K, 3) rigidly so that its first pose is ``start_true``."""
    dth = start_true[2] - est[0, 2]
    c, s = math.cos(dth), math.sin(dth)
    xy = est[:, :2] - est[0, :2]
    out = np.empty_like(est)
    out[:, 0] = start_true[0] + c * xy[:, 0] - s * xy[:, 1]
    out[:, 1] = start_true[1] + s * xy[:, 0] + c * xy[:, 1]
    out[:, 2] = est[:, 2] + dth
    return out


def ate(est: np.ndarray, truth: np.ndarray) -> float:
    """RMS of the position errors (m) between two (K, 3) trajectories at the same times."""
    if len(est) == 0:
        return float("nan")
    e = est[:, :2] - truth[:, :2]
    return float(np.sqrt(np.mean(np.sum(e * e, axis=1))))


def pose_error(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """(position error m, absolute heading error rad) between two poses."""
    dth = wrap_angle(a[2] - b[2])
    return float(math.hypot(a[0] - b[0], a[1] - b[1])), float(abs(dth))


def outline_mask(segs: np.ndarray, geo: GridGeometry) -> np.ndarray:
    """(ny, nx) cells crossed by segments (M, 4), sampled every res/8."""
    mask = np.zeros(geo.shape, bool)
    if len(segs) == 0:
        return mask
    res = geo.resolution
    px, py = sample_segments(segs, res / 8.0)
    ix = np.floor((px - geo.x0) / res).astype(np.int64)
    iy = np.floor((py - geo.y0) / res).astype(np.int64)
    ok = (ix >= 0) & (iy >= 0) & (ix < geo.nx) & (iy < geo.ny)
    mask[iy[ok], ix[ok]] = True
    return mask


def dilate(mask: np.ndarray, cells: int = 1) -> np.ndarray:
    """Chebyshev dilation by ``cells`` (3x3 per step)."""
    out = mask.copy()
    for _ in range(cells):
        m = out.copy()
        m[1:, :] |= out[:-1, :]
        m[:-1, :] |= out[1:, :]
        m2 = m.copy()
        m2[:, 1:] |= m[:, :-1]
        m2[:, :-1] |= m[:, 1:]
        out = m2
    return out


def near_path(path_xy: np.ndarray, geo: GridGeometry, range_m: float) -> np.ndarray:
    """(ny, nx) cells whose centre is within range_m of a point of the path (K, 2)."""
    res = geo.resolution
    cx = geo.x0 + (np.arange(geo.nx) + 0.5) * res
    cy = geo.y0 + (np.arange(geo.ny) + 0.5) * res
    mask = np.zeros(geo.shape, bool)
    if len(path_xy) == 0:
        return mask
    # thin the path to points ~res/2 apart
    keep = [0]
    for i in range(1, len(path_xy)):
        if np.hypot(*(path_xy[i] - path_xy[keep[-1]])) >= res / 2:
            keep.append(i)
    pts = path_xy[keep]
    r2 = range_m * range_m
    for p in pts:
        jx = np.flatnonzero(np.abs(cx - p[0]) <= range_m)
        jy = np.flatnonzero(np.abs(cy - p[1]) <= range_m)
        if len(jx) == 0 or len(jy) == 0:
            continue
        dx = (cx[jx] - p[0])[None, :]
        dy = (cy[jy] - p[1])[:, None]
        mask[np.ix_(jy, jx)] |= dx * dx + dy * dy <= r2
    return mask


def map_scores(occ: np.ndarray, truth_outline: np.ndarray, region: np.ndarray, threshold: float = 0.5) -> dict:
    """Precision, recall and F1 of occupied cells (one-cell tolerance) inside ``region``."""
    pred = np.nan_to_num(occ, nan=0.0) >= threshold
    pred_r = pred & region
    true_r = truth_outline & region
    n_pred = int(pred_r.sum())
    n_true = int(true_r.sum())
    precision = float((pred_r & dilate(truth_outline)).sum() / n_pred) if n_pred else float("nan")
    recall = float((true_r & dilate(pred)).sum() / n_true) if n_true else float("nan")
    if n_pred and n_true and precision + recall > 0:
        f1 = 2 * precision * recall / (precision + recall)
    else:
        f1 = float("nan")
    return {"map_precision": precision, "map_recall": recall, "map_f1": float(f1),
            "map_cells_predicted": n_pred, "map_cells_true": n_true}


def object_outline(obj, geo: GridGeometry) -> np.ndarray:
    return outline_mask(np.asarray(obj.segments(), np.float64).reshape(-1, 4), geo)


def changed_object_report(changes, occ: np.ndarray, truth_outline: np.ndarray, geo: GridGeometry,
                          threshold: float = 0.5, erased_share: float = 0.5,
                          detected_share: float = 0.25) -> list[dict]:
    """One dict per changed object: erased at its prior place / detected at its true one."""
    pred = np.nan_to_num(occ, nan=0.0) >= threshold
    pred_tol = dilate(pred)
    near_truth = dilate(truth_outline)
    out = []
    for oid, kind, truth_obj, prior_obj in changes:
        row: dict = {"id": oid, "change": kind}
        if prior_obj is not None:
            cells = object_outline(prior_obj, geo) & ~near_truth
            n = int(cells.sum())
            share = float((~pred[cells]).mean()) if n else float("nan")
            row["prior_cells"] = n
            row["erased_share"] = share
            row["erased"] = bool(n and share >= erased_share)
        if truth_obj is not None:
            cells = object_outline(truth_obj, geo)
            n = int(cells.sum())
            share = float(pred_tol[cells].mean()) if n else float("nan")
            row["true_cells"] = n
            row["mapped_share"] = share
            row["detected"] = bool(n and share >= detected_share)
        out.append(row)
    return out

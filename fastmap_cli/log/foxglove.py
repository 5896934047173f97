"""Foxglove well-known messages (JSON encoding) used in results: poses, grids, transforms, scans.

Poses are planar: (x, y, theta) <-> position (x, y, 0) and a yaw-only quaternion.
Grids carry one FLOAT32 field ``occupancy`` (0 free .. 1 occupied, NaN unknown); row 0 is
the bottom row (lowest y), the grid pose is the world position of cell (0, 0)'s corner.
Frames: ``map`` (world), ``base_link`` (robot centre, x forward), one frame per sensor
named by its id (``ir0``, ``sonar3``, ``laser``); see ``/tf`` in result.mcap.
``fastmap.GridUpdate`` (not a Foxglove type) carries the changed cells of a grid.
"""

from __future__ import annotations

import base64
import math

import numpy as np

from fastmap_cli.log.writer import base64_text, dumps

FLOAT32 = 7


def timestamp(t_ns: int) -> dict:
    t_ns = int(t_ns)
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


def timestamp_ns(ts: dict) -> int:
    return int(ts["sec"]) * 1_000_000_000 + int(ts["nsec"])


def pose(x: float, y: float, theta: float) -> dict:
    half = 0.5 * float(theta)
    return {
        "position": {"x": float(x), "y": float(y), "z": 0.0},
        "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(half), "w": math.cos(half)},
    }


def yaw_of(orientation: dict) -> float:
    q = orientation
    return math.atan2(2.0 * (q["w"] * q["z"] + q["x"] * q["y"]), 1.0 - 2.0 * (q["y"] ** 2 + q["z"] ** 2))


def pose_in_frame(t_ns: int, x: float, y: float, theta: float, frame_id: str = "map") -> dict:
    """foxglove.PoseInFrame for a planar pose (m, m, rad)."""
    return {"timestamp": timestamp(t_ns), "frame_id": frame_id, "pose": pose(x, y, theta)}


def pose_from_message(msg: dict) -> tuple[float, float, float]:
    p = msg["pose"]
    return p["position"]["x"], p["position"]["y"], yaw_of(p["orientation"])


def poses_in_frame(t_ns: int, xs, ys, thetas, frame_id: str = "map") -> dict:
    """foxglove.PosesInFrame for arrays of planar poses, shapes (P,)."""
    return {
        "timestamp": timestamp(t_ns),
        "frame_id": frame_id,
        "poses": [pose(x, y, th) for x, y, th in
                  zip(np.asarray(xs).tolist(), np.asarray(ys).tolist(), np.asarray(thetas).tolist())],
    }


def poses_in_frame_json(t_ns: int, xs, ys, thetas, frame_id: str = "map") -> bytes:
    """``log.writer.dumps(poses_in_frame(...))``, the same bytes, without the dicts: a pose's
    text from the reprs of its floats, as json writes them (/slam/particles, every iteration)."""
    xs, ys, ths = (np.asarray(a, np.float64).reshape(-1) for a in (xs, ys, thetas))
    if not (np.isfinite(xs).all() and np.isfinite(ys).all() and np.isfinite(ths).all()):
        return dumps(poses_in_frame(t_ns, xs, ys, ths, frame_id))   # raises as json does
    head = dumps({"timestamp": timestamp(t_ns), "frame_id": frame_id, "poses": []})
    sin, cos = math.sin, math.cos
    body = ",".join(
        f'{{"position":{{"x":{x!r},"y":{y!r},"z":0.0}},'
        f'"orientation":{{"x":0.0,"y":0.0,"z":{sin(0.5 * th)!r},"w":{cos(0.5 * th)!r}}}}}'
        for x, y, th in zip(xs.tolist(), ys.tolist(), ths.tolist()))
    return head[:-2] + body.encode() + b"]}"


def poses_from_message(msg: dict) -> np.ndarray:
    """(P, 3) array of (x, y, theta)."""
    rows = [(p["position"]["x"], p["position"]["y"], yaw_of(p["orientation"])) for p in msg["poses"]]
    return np.asarray(rows, dtype=np.float64).reshape(-1, 3)


def grid_message(t_ns: int, occupancy: np.ndarray, origin: tuple[float, float], resolution: float,
                 frame_id: str = "map") -> dict:
    """foxglove.Grid from a float32 (ny, nx) occupancy array (NaN = unknown)."""
    occ = np.ascontiguousarray(occupancy, dtype="<f4")
    ny, nx = occ.shape
    return {
        "timestamp": timestamp(t_ns),
        "frame_id": frame_id,
        "pose": pose(origin[0], origin[1], 0.0),
        "column_count": int(nx),
        "cell_size": {"x": float(resolution), "y": float(resolution)},
        "row_stride": int(nx * 4),
        "cell_stride": 4,
        "fields": [{"name": "occupancy", "offset": 0, "type": FLOAT32}],
        "data": base64_text(occ.tobytes()),
    }


def grid_from_message(msg: dict) -> tuple[np.ndarray, tuple[float, float], float]:
    """(occupancy (ny, nx) float32, origin (x0, y0), resolution) from a foxglove.Grid."""
    fields = {f["name"]: f for f in msg["fields"]}
    field = fields.get("occupancy") or msg["fields"][0]
    if field["type"] != FLOAT32:
        raise ValueError(f"grid field {field['name']!r} has type {field['type']}, expected FLOAT32 (7)")
    raw = base64.b64decode(msg["data"])
    nx = int(msg["column_count"])
    row_stride = int(msg["row_stride"])
    cell_stride = int(msg["cell_stride"])
    ny = len(raw) // row_stride if row_stride else 0
    buf = np.frombuffer(raw, dtype=np.uint8)[: ny * row_stride].reshape(ny, row_stride)
    cols = buf[:, field["offset"] : field["offset"] + cell_stride * nx].reshape(ny, nx, cell_stride)[:, :, :4]
    occ = np.ascontiguousarray(cols).view("<f4").reshape(ny, nx).astype(np.float32)
    pos = msg["pose"]["position"]
    return occ, (pos["x"], pos["y"]), float(msg["cell_size"]["x"])


def frame_transform(t_ns: int, parent: str, child: str, x: float, y: float, theta: float, z: float = 0.0) -> dict:
    """foxglove.FrameTransform: the child frame at planar pose (x, y, theta) (m, m, rad) in the parent."""
    p = pose(x, y, theta)
    p["position"]["z"] = float(z)
    return {"timestamp": timestamp(t_ns), "parent_frame_id": parent, "child_frame_id": child,
            "translation": p["position"], "rotation": p["orientation"]}


def laser_scan(t_ns: int, frame_id: str, ranges, start_angle: float = 0.0, end_angle: float = 0.0,
               intensities=None) -> dict:
    """foxglove.LaserScan at the origin of ``frame_id``: ``ranges`` (m), evenly spaced from
    ``start_angle`` to ``end_angle`` (rad, counter-clockwise from the frame's x axis)."""
    ranges = [float(r) for r in np.asarray(ranges, dtype=np.float64).reshape(-1)]
    inten = [] if intensities is None else [float(v) for v in np.asarray(intensities, dtype=np.float64).reshape(-1)]
    return {"timestamp": timestamp(t_ns), "frame_id": frame_id, "pose": pose(0.0, 0.0, 0.0),
            "start_angle": float(start_angle), "end_angle": float(end_angle), "ranges": ranges, "intensities": inten}


def grid_update_message(t_ns: int, iteration: int, indices: np.ndarray, values: np.ndarray, shape,
                        origin: tuple[float, float], resolution: float, frame_id: str = "map") -> dict:
    """fastmap.GridUpdate: ``values`` (float32, NaN unknown) at flat row-major ``indices`` of a
    grid of ``shape`` = (ny, nx) cells."""
    ny, nx = shape
    return {
        "timestamp": timestamp(t_ns), "frame_id": frame_id, "iteration": int(iteration),
        "column_count": int(nx), "row_count": int(ny), "cell_size": float(resolution),
        "origin": {"x": float(origin[0]), "y": float(origin[1])},
        "indices": base64_text(np.ascontiguousarray(indices, dtype="<i4").tobytes()),
        "values": base64_text(np.ascontiguousarray(values, dtype="<f4").tobytes()),
    }


def grid_update_from_message(msg: dict) -> tuple[np.ndarray, np.ndarray, tuple[int, int], tuple[float, float], float]:
    """(indices int64 (K,), values float32 (K,), shape (ny, nx), origin (x0, y0), resolution)."""
    idx = np.frombuffer(base64.b64decode(msg["indices"]), dtype="<i4").astype(np.int64)
    val = np.frombuffer(base64.b64decode(msg["values"]), dtype="<f4").astype(np.float32)
    shape = (int(msg["row_count"]), int(msg["column_count"]))
    if len(idx) != len(val):
        raise ValueError(f"{len(idx)} indices but {len(val)} values")
    if len(idx) and (idx.min() < 0 or idx.max() >= shape[0] * shape[1]):
        raise ValueError(f"cell index outside the {shape[0]} x {shape[1]} grid")
    return idx, val, shape, (float(msg["origin"]["x"]), float(msg["origin"]["y"])), float(msg["cell_size"])


def changed_cells(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """Flat indices where two grids of one shape differ (NaN equals NaN)."""
    a, b = before.reshape(-1), after.reshape(-1)
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    return np.flatnonzero(~same)

"""Rover paths, terrain-following poses and acquisition plans (numpy only)."""
from __future__ import annotations

import math
from typing import Any, Dict, List

import numpy as np

from .camera import ptu_settings, quat_from_matrix
from .rng import stream
from .spec import SpecError

_DS = 0.01  # path sampling (m)


def _integrate_heading(heading: np.ndarray, start: np.ndarray) -> np.ndarray:
    d = np.stack([np.cos(heading[:-1]), np.sin(heading[:-1])], axis=1) * _DS
    return np.vstack([start[None, :], start[None, :] + np.cumsum(d, axis=0)])


def _catmull_rom(points: np.ndarray) -> np.ndarray:
    """Centripetal Catmull-Rom spline through points, densely sampled."""
    p = np.vstack([2 * points[0] - points[1], points, 2 * points[-1] - points[-2]])
    out = []
    for i in range(1, len(p) - 2):
        p0, p1, p2, p3 = p[i - 1], p[i], p[i + 1], p[i + 2]
        t0 = 0.0
        t1 = t0 + max(np.linalg.norm(p1 - p0), 1e-9) ** 0.5
        t2 = t1 + max(np.linalg.norm(p2 - p1), 1e-9) ** 0.5
        t3 = t2 + max(np.linalg.norm(p3 - p2), 1e-9) ** 0.5
        n = max(2, int(np.linalg.norm(p2 - p1) / _DS * 1.5))
        t = np.linspace(t1, t2, n, endpoint=False)[:, None]
        a1 = (t1 - t) / (t1 - t0) * p0 + (t - t0) / (t1 - t0) * p1
        a2 = (t2 - t) / (t2 - t1) * p1 + (t - t1) / (t2 - t1) * p2
        a3 = (t3 - t) / (t3 - t2) * p2 + (t - t2) / (t3 - t2) * p3
        b1 = (t2 - t) / (t2 - t0) * a1 + (t - t0) / (t2 - t0) * a2
        b2 = (t3 - t) / (t3 - t1) * a2 + (t - t1) / (t3 - t1) * a3
        out.append((t2 - t) / (t2 - t1) * b1 + (t - t1) / (t2 - t1) * b2)
    out.append(points[-1][None, :])
    return np.vstack(out)


def _resample(poly: np.ndarray, ds: float = _DS) -> np.ndarray:
    seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(2, int(round(s[-1] / ds)) + 1)
    si = np.linspace(0, s[-1], n)
    return np.stack([np.interp(si, s, poly[:, 0]), np.interp(si, s, poly[:, 1])], axis=1)


def plan_path(spec: Dict[str, Any]) -> np.ndarray:
    """The rover path as an (N, 2) polyline sampled every ~1 cm, in the world frame."""
    t = spec["trajectory"]
    rng = stream(spec["seed"], "trajectory")
    h0 = math.radians(t["heading_deg"])
    L = t["length_m"]
    n = max(2, int(round(L / _DS)) + 1)
    s = np.linspace(0, L, n)
    if t["type"] == "straight":
        heading = np.full(n, h0)
    elif t["type"] == "arc":
        sign = 1.0 if t["arc_left"] else -1.0
        heading = h0 + sign * s / t["arc_radius_m"]
    elif t["type"] == "random_turns":
        step = t["turn_every_m"]
        nturn = int(L // step)
        turns = rng.uniform(-1, 1, nturn) * math.radians(t["max_turn_deg"])
        ramp = min(2.0, step / 2)
        heading = np.full(n, h0)
        for k, dth in enumerate(turns):
            s0 = (k + 1) * step - ramp / 2
            heading += dth * np.clip((s - s0) / ramp, 0, 1)
    else:  # waypoints
        pts = np.array(t["waypoints"], dtype=np.float64)
        poly = _resample(_catmull_rom(pts))
        return poly
    poly = _integrate_heading(heading, np.zeros(2))
    if t["start"] is None:
        lo, hi = poly.min(axis=0), poly.max(axis=0)
        poly = poly - (lo + hi) / 2
    else:
        poly = poly + np.array(t["start"][0])
    return poly


def check_inside(spec: Dict[str, Any], poly: np.ndarray) -> None:
    hx = spec["terrain"]["size_x_m"] / 2 - spec["trajectory"]["margin_m"]
    hy = spec["terrain"]["size_y_m"] / 2 - spec["trajectory"]["margin_m"]
    bad = (np.abs(poly[:, 0]) > hx) | (np.abs(poly[:, 1]) > hy)
    if bad.any():
        p = poly[np.argmax(bad)]
        raise SpecError("trajectory: the path reaches (%.1f, %.1f) m, outside the terrain less trajectory.margin_m "
                        "(|x| <= %.1f, |y| <= %.1f); shorten trajectory.length_m, move trajectory.start or enlarge the terrain"
                        % (p[0], p[1], hx, hy))


def path_length(poly: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(poly, axis=0), axis=1)))


def rover_pose(terrain, spec: Dict[str, Any], x: np.ndarray, y: np.ndarray, heading: np.ndarray):
    """world_from_rover rotations (N, 3, 3) and translations (N, 3) following the terrain."""
    wb = spec["rover"]["wheelbase_m"] / 2
    tr = spec["rover"]["track_m"] / 2
    c, s = np.cos(heading), np.sin(heading)
    fx, fy = c, s  # forward
    lx, ly = -s, c  # left
    pts = []
    for a, b in ((wb, tr), (wb, -tr), (-wb, tr), (-wb, -tr)):
        pts.append(terrain.height(x + a * fx + b * lx, y + a * fy + b * ly))
    zfl, zfr, zrl, zrr = pts
    slope_fwd = ((zfl + zfr) - (zrl + zrr)) / (4 * wb)
    slope_left = ((zfl + zrl) - (zfr + zrr)) / (4 * tr)
    zc = terrain.height(x, y)  # origin on the ground below the body centre; attitude from the wheels
    xa = np.stack([fx, fy, slope_fwd], axis=1)
    ya = np.stack([lx, ly, slope_left], axis=1)
    xa /= np.linalg.norm(xa, axis=1, keepdims=True)
    za = np.cross(xa, ya)
    za /= np.linalg.norm(za, axis=1, keepdims=True)
    ya = np.cross(za, xa)
    R = np.stack([xa, ya, za], axis=2)
    t = np.stack([x, y, zc], axis=1)
    return R, t


def tilt_deg(R: np.ndarray) -> np.ndarray:
    """The rover's tilt (angle of its z axis from the vertical, deg) of world_from_rover rotations (N, 3, 3)."""
    return np.degrees(np.arccos(np.clip(R[:, 2, 2], -1.0, 1.0)))


def check_tilt(spec: Dict[str, Any], s_acq: np.ndarray, R: np.ndarray, t: np.ndarray) -> None:
    """Refuse a path that tilts the rover beyond rover.max_tilt_deg (every acquisition, before any frames subset)."""
    tilt = tilt_deg(R)
    limit = spec["rover"]["max_tilt_deg"]
    k = int(np.argmax(tilt))
    if tilt[k] > limit:
        raise SpecError("trajectory: the rover would tilt %.1f deg at %.1f m along the path, (%.1f, %.1f) m, where "
                        "rover.max_tilt_deg allows %.1f (median tilt %.1f deg): no rover drives that; lower the relief "
                        "(terrain.hills.amplitude_m, terrain.craters.max_path_wall_slope_deg), move the path or raise "
                        "rover.max_tilt_deg" % (tilt[k], s_acq[k], t[k, 0], t[k, 1], limit, float(np.median(tilt))))


def acquisitions(spec: Dict[str, Any], terrain, poly: np.ndarray) -> List[Dict[str, Any]]:
    """Every acquisition of the dataset (after the frames subset), in order."""
    a = spec["acquisition"]
    seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    s_path = np.concatenate([[0.0], np.cumsum(seg)])
    L = s_path[-1]
    step = a["step_m"] if a["mode"] == "continuous" else a["panorama_step_m"]
    s_acq = np.arange(0.0, L + 1e-9, step)
    x = np.interp(s_acq, s_path, poly[:, 0])
    y = np.interp(s_acq, s_path, poly[:, 1])
    # tangent heading from a 10 cm centred difference
    e = 0.05
    xa = np.interp(np.clip(s_acq + e, 0, L), s_path, poly[:, 0]) - np.interp(np.clip(s_acq - e, 0, L), s_path, poly[:, 0])
    ya = np.interp(np.clip(s_acq + e, 0, L), s_path, poly[:, 1]) - np.interp(np.clip(s_acq - e, 0, L), s_path, poly[:, 1])
    heading = np.arctan2(ya, xa)
    R, t = rover_pose(terrain, spec, x, y, heading)
    check_tilt(spec, s_acq, R, t)
    speed = spec["trajectory"]["speed_m_s"]
    settings = ptu_settings(spec)
    out = []
    for k in range(len(s_acq)):
        t0 = s_acq[k] / speed + k * len(settings) * (a["ptu_move_s"] if len(settings) > 1 else 0.0)
        for j, (pan, tilt) in enumerate(settings):
            out.append({"s": float(s_acq[k]), "t": float(t0 + j * (a["ptu_move_s"] if len(settings) > 1 else 0.0)),
                        "R": R[k], "p": t[k], "q": quat_from_matrix(R[k]), "pan": pan, "tilt": tilt})
    fr = a["frames"]
    if fr is not None:
        if fr[0] >= len(out):
            raise SpecError("acquisition.frames: first frame %d is past the last acquisition (%d frames)" % (fr[0], len(out)))
        out = out[fr[0]:min(fr[1], len(out))]
    for i, acq in enumerate(out):
        acq["frame"] = i
    return out


def world_from_rover(acq: Dict[str, Any]) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = acq["R"]
    m[:3, 3] = acq["p"]
    return m

"""Stereo bench geometry (numpy only).

Frames (docs/dataset-format.md): rover R = x forward, y left, z up; camera C =
OpenCV (x right, y down, z forward) at the left optical centre. Blender
cameras look down their -z axis with +y up; ``blender_from_opencv`` is the one
place where the two conventions meet.
"""
from __future__ import annotations

import math
from typing import Any, Dict, List, Tuple

import numpy as np

# Columns: the OpenCV camera axes expressed in Blender camera axes.
# OpenCV x (right) = Blender x; OpenCV y (down) = Blender -y; OpenCV z (forward) = Blender -z.
_CV_IN_BLENDER = np.diag([1.0, -1.0, -1.0])


def blender_from_opencv(world_from_cv: np.ndarray) -> np.ndarray:
    """World pose of a Blender camera object from the world pose of an OpenCV camera (4x4)."""
    out = np.array(world_from_cv, dtype=np.float64).copy()
    out[:3, :3] = out[:3, :3] @ _CV_IN_BLENDER
    return out


def opencv_from_blender(world_from_blender: np.ndarray) -> np.ndarray:
    """Inverse of ``blender_from_opencv`` (the flip is its own inverse)."""
    return blender_from_opencv(world_from_blender)


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


# OpenCV camera looking along rover +x with pan = tilt = 0: columns are the
# camera x (right = rover -y), y (down = rover -z), z (forward = rover +x).
_R_ROVER_FROM_CV0 = np.array([[0, 0, 1.0], [-1.0, 0, 0], [0, -1.0, 0]])


def intrinsics(cam: Dict[str, Any]) -> Dict[str, float]:
    """Pinhole intrinsics, square pixels, principal point at the image centre.

    Pixel centres are at integer coordinates, so the centre of a W-pixel-wide
    image is (W - 1) / 2.
    """
    w, h = cam["width"], cam["height"]
    fx = (w / 2.0) / math.tan(math.radians(cam["hfov_deg"]) / 2.0)
    return {"fx": fx, "fy": fx, "cx": (w - 1) / 2.0, "cy": (h - 1) / 2.0, "width": w, "height": h}


def rover_from_camera(cam: Dict[str, Any], pan_deg: float, tilt_deg: float) -> np.ndarray:
    """4x4 pose of the left camera (OpenCV frame) in the rover frame.

    The PTU head sits at (mast_x_m, 0, mast_height_m); pan turns about the
    rover z axis (positive left), tilt about the panned y axis (positive up);
    the left camera is baseline/2 to the left of the head.
    """
    r_ptu = rot_z(math.radians(pan_deg)) @ rot_y(-math.radians(tilt_deg))
    head = np.array([cam["mast_x_m"], 0.0, cam["mast_height_m"]])
    t = head + r_ptu @ np.array([0.0, cam["baseline_m"] / 2.0, 0.0])
    out = np.eye(4)
    out[:3, :3] = r_ptu @ _R_ROVER_FROM_CV0
    out[:3, 3] = t
    return out


def project(K: Dict[str, float], cam_from_world: np.ndarray, p_world: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Project world points (N, 3) to pixels (N, 2) and camera z (N,)."""
    p = np.asarray(p_world, dtype=np.float64).reshape(-1, 3)
    pc = p @ cam_from_world[:3, :3].T + cam_from_world[:3, 3]
    z = pc[:, 2]
    u = K["fx"] * pc[:, 0] / z + K["cx"]
    v = K["fy"] * pc[:, 1] / z + K["cy"]
    return np.stack([u, v], axis=1), z


def ptu_settings(spec: Dict[str, Any]) -> List[Tuple[float, float]]:
    """The (pan, tilt) settings of the acquisition mode, in acquisition order."""
    a = spec["acquisition"]
    if a["mode"] == "continuous":
        return [(a["pan_deg"], a["tilt_deg"])]
    p = max(0.0, (a["panorama_coverage_deg"] - spec["camera"]["hfov_deg"]) / 2.0)
    return [(p, a["tilt_deg"]), (0.0, a["tilt_deg"]), (-p, a["tilt_deg"])]


def calib_json(spec: Dict[str, Any]) -> Dict[str, Any]:
    cam = spec["camera"]
    K = intrinsics(cam)
    ptu = []
    for pan, tilt in ptu_settings(spec):
        ptu.append({"pan_deg": pan, "tilt_deg": tilt,
                    "rover_from_camera": [[float(v) for v in row] for row in rover_from_camera(cam, pan, tilt)]})
    return {"width": cam["width"], "height": cam["height"], "fx": K["fx"], "fy": K["fy"],
            "cx": K["cx"], "cy": K["cy"], "baseline_m": cam["baseline_m"], "rectified": True, "ptu": ptu}


def quat_from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z), w >= 0, of a rotation matrix."""
    m = np.asarray(R, dtype=np.float64)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    if q[0] < 0:
        q = -q
    return q


def matrix_from_quat(q: np.ndarray) -> np.ndarray:
    w, x, y, z = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])

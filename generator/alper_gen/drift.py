"""Dead-reckoning drift model (numpy only).

odometry.csv keeps the first ground-truth pose, then integrates the
ground-truth increments expressed in the previous rover heading frame, with:

* scale error: each planar step is multiplied by (1 + scale_error_pct / 100);
* heading drift: the heading gains heading_drift_deg_per_m per metre driven;
* random walk: per step of length d, Gaussian noise of sigma
  position_noise_m_per_sqrt_m * sqrt(d) on each planar axis and
  heading_noise_deg_per_sqrt_m * sqrt(d) on the heading.

Height increments, roll and pitch are those of the ground truth (an IMU gives
them); only x, y and yaw drift. Frames at the same place (panoramas) have a
zero step and therefore no added error.
"""
from __future__ import annotations

import math
from typing import Any, Dict, List

import numpy as np

from .camera import quat_from_matrix, rot_z
from .rng import stream


def _yaw(R: np.ndarray) -> float:
    return math.atan2(R[1, 0], R[0, 0])


def odometry(spec: Dict[str, Any], acqs: List[Dict[str, Any]]) -> List[Dict[str, Any]]:
    o = spec["odometry"]
    rng = stream(spec["seed"], "odometry")
    out = []
    if not acqs:
        return out
    p = acqs[0]["p"].copy()
    yaw = _yaw(acqs[0]["R"])
    for k, a in enumerate(acqs):
        if k > 0:
            prev = acqs[k - 1]
            dp = a["p"] - prev["p"]
            yaw_prev_gt = _yaw(prev["R"])
            c, s = math.cos(yaw_prev_gt), math.sin(yaw_prev_gt)
            fwd = c * dp[0] + s * dp[1]
            left = -s * dp[0] + c * dp[1]
            d = math.hypot(fwd, left)
            noise = rng.standard_normal(3)
            scale = 1.0 + o["scale_error_pct"] / 100.0
            fwd = fwd * scale + noise[0] * o["position_noise_m_per_sqrt_m"] * math.sqrt(d)
            left = left * scale + noise[1] * o["position_noise_m_per_sqrt_m"] * math.sqrt(d)
            cy, sy = math.cos(yaw), math.sin(yaw)
            p = p + np.array([cy * fwd - sy * left, sy * fwd + cy * left, dp[2]])
            dyaw = math.atan2(math.sin(_yaw(a["R"]) - yaw_prev_gt), math.cos(_yaw(a["R"]) - yaw_prev_gt))
            yaw = yaw + dyaw + math.radians(o["heading_drift_deg_per_m"]) * d \
                + noise[2] * math.radians(o["heading_noise_deg_per_sqrt_m"]) * math.sqrt(d)
        R = rot_z(yaw - _yaw(a["R"])) @ a["R"]
        out.append(dict(a, p=p.copy(), R=R, q=quat_from_matrix(R)))
    return out

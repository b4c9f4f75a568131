"""Python-side dataset check: the list of docs/dataset-format.md "What `alper check DIR` verifies".

``check(root)`` returns a list of "file: reason" strings (empty when the dataset is valid).
"""
from __future__ import annotations

import json
import math
import os
from typing import Any, Dict, List

import numpy as np

from . import exr, images, writer

_MANIFEST_TYPES = {"format": str, "format_version": int, "name": str, "seed": int, "scene": dict,
                   "generator": dict, "frame_count": int, "files": dict, "timings": dict, "complete": bool}
_GEOREF = {"x0": (int, float), "y0": (int, float), "resolution_m": (int, float), "width": int, "height": int}


def _read_csv(path: str):
    with open(path) as f:
        lines = [l.rstrip("\n") for l in f if l.strip()]
    return lines[0].split(","), [l.split(",") for l in lines[1:]]


def check(root: str, verify_checksums: bool = True) -> List[str]:
    errs: List[str] = []
    mp = os.path.join(root, "manifest.json")
    try:
        with open(mp) as f:
            man = json.load(f)
    except (OSError, json.JSONDecodeError) as e:
        return ["manifest.json: cannot be read (%s)" % e]
    for k, t in _MANIFEST_TYPES.items():
        if k not in man:
            errs.append("manifest.json: missing key %s" % k)
        elif not isinstance(man[k], t) or (t is int and isinstance(man[k], bool)):
            errs.append("manifest.json: %s has the wrong type" % k)
    if errs:
        return errs
    if man["format"] != writer.FORMAT or man["format_version"] != writer.FORMAT_VERSION:
        errs.append("manifest.json: unknown format %s v%s" % (man["format"], man["format_version"]))
    if man["complete"] is not True:
        errs.append("manifest.json: complete is not true")
    for k in ("version", "blender"):
        if not isinstance(man["generator"].get(k), str):
            errs.append("manifest.json: generator.%s missing" % k)
    for rel, e in man["files"].items():
        full = os.path.join(root, rel)
        if not os.path.isfile(full):
            errs.append("%s: listed in the manifest but missing" % rel)
            continue
        if os.path.getsize(full) != e.get("bytes"):
            errs.append("%s: size %d != manifest %s" % (rel, os.path.getsize(full), e.get("bytes")))
        elif verify_checksums and writer.sha256(full) != e.get("sha256"):
            errs.append("%s: SHA-256 differs from the manifest" % rel)
    n = man["frame_count"]
    for k in range(n):
        for f in ("left.png", "right.png", "depth.exr"):
            rel = "rover/frames/%06d/%s" % (k, f)
            if rel not in man["files"]:
                errs.append("%s: frame file not listed in the manifest" % rel)
    # sidecars
    for name, img in (("ortho", "orbital/ortho.png"), ("dtm", "orbital/dtm.exr")):
        rel = "orbital/%s.json" % name
        try:
            with open(os.path.join(root, rel)) as f:
                g = json.load(f)
        except (OSError, json.JSONDecodeError) as e:
            errs.append("%s: cannot be read (%s)" % (rel, e))
            continue
        for k, t in _GEOREF.items():
            if not isinstance(g.get(k), t) or isinstance(g.get(k), bool):
                errs.append("%s: %s missing or of the wrong type" % (rel, k))
        if isinstance(g.get("resolution_m"), (int, float)) and g["resolution_m"] <= 0:
            errs.append("%s: resolution_m must be > 0" % rel)
        try:
            a = images.read_png(os.path.join(root, img)) if img.endswith(".png") else exr.read_exr_channel(os.path.join(root, img), "Y")
        except (OSError, ValueError) as e:
            errs.append("%s: cannot be read (%s)" % (img, e))
            continue
        if a.ndim != 2 or a.shape != (g.get("height"), g.get("width")):
            errs.append("%s: size %s != sidecar %sx%s" % (img, a.shape[::-1], g.get("width"), g.get("height")))
        if name == "ortho":
            if a.dtype != np.uint16:
                errs.append("%s: not a 16-bit grey PNG" % img)
            sun = g.get("sun", {})
            if not (0 <= sun.get("elevation_deg", -1) <= 90 and 0 <= sun.get("azimuth_deg", -1) < 360):
                errs.append("orbital/ortho.json: sun missing or out of range")
        elif np.isnan(a).any():
            errs.append("%s: contains NaN" % img)
    # calibration
    try:
        with open(os.path.join(root, "rover", "calib.json")) as f:
            cal = json.load(f)
        W, H = cal["width"], cal["height"]
        ptu = [(p["pan_deg"], p["tilt_deg"]) for p in cal["ptu"]]
        for p in cal["ptu"]:
            if np.array(p["rover_from_camera"]).shape != (4, 4):
                errs.append("rover/calib.json: rover_from_camera is not 4x4")
        if not cal["baseline_m"] > 0:
            errs.append("rover/calib.json: baseline_m must be > 0")
    except (OSError, KeyError, TypeError, json.JSONDecodeError) as e:
        return errs + ["rover/calib.json: cannot be used (%s)" % e]
    # CSVs
    for rel in ("rover/poses.csv", "rover/odometry.csv"):
        try:
            cols, rows = _read_csv(os.path.join(root, rel))
        except OSError as e:
            errs.append("%s: cannot be read (%s)" % (rel, e))
            continue
        if cols != writer.POSE_COLUMNS:
            errs.append("%s: columns %s != %s" % (rel, cols, writer.POSE_COLUMNS))
            continue
        try:
            a = np.array([[float(c) for c in r] for r in rows])
        except ValueError:
            errs.append("%s: non-numeric cell" % rel)
            continue
        if len(a) != n or (n and not np.array_equal(a[:, 0], np.arange(n))):
            errs.append("%s: frames are not 0..%d" % (rel, n - 1))
        if n and np.abs(np.linalg.norm(a[:, 5:9], axis=1) - 1).max() > 1e-6:
            errs.append("%s: quaternion not unit within 1e-6" % rel)
        for r in a:
            if not any(abs(r[9] - p) <= 1e-6 and abs(r[10] - t) <= 1e-6 for p, t in ptu):
                errs.append("%s: frame %d pan/tilt %g/%g not in calib.json" % (rel, int(r[0]), r[9], r[10]))
                break
    try:
        cols, rows = _read_csv(os.path.join(root, "orbital", "rocks.csv"))
        if cols != writer.ROCK_COLUMNS:
            errs.append("orbital/rocks.csv: columns %s != %s" % (cols, writer.ROCK_COLUMNS))
        else:
            ids = [int(r[0]) for r in rows]
            [float(c) for r in rows for c in r]
            if len(set(ids)) != len(ids):
                errs.append("orbital/rocks.csv: duplicate ids")
    except (OSError, ValueError) as e:
        errs.append("orbital/rocks.csv: %s" % e)
    for k in range(n):
        rel = "rover/frames/%06d/depth.exr" % k
        try:
            d = exr.read_exr_channel(os.path.join(root, rel), "Y")
            if d.shape != (H, W):
                errs.append("%s: size %s != calibration %dx%d" % (rel, d.shape[::-1], W, H))
        except (OSError, ValueError) as e:
            errs.append("%s: %s" % (rel, e))
    return errs

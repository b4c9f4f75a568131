"""Dataset writer: CSVs, JSON sidecars, checksums and the manifest (numpy only).

Implements docs/dataset-format.md on the Python side. The manifest is
rewritten atomically (temp file + os.replace) after every step with
``"complete": false`` and the files finished so far; the last write sets
``"complete": true``. A re-run reads it back, re-verifies the listed files and
skips the steps already done.
"""
from __future__ import annotations

import hashlib
import json
import os
from typing import Any, Dict, Iterable, List, Optional

import numpy as np

from . import __version__

FORMAT = "alper-dataset"
FORMAT_VERSION = 1
POSE_COLUMNS = ["frame", "t", "x", "y", "z", "qw", "qx", "qy", "qz", "pan", "tilt"]
ROCK_COLUMNS = ["id", "x", "y", "z", "diameter_m", "height_m"]


def sha256(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def file_entry(path: str) -> Dict[str, Any]:
    return {"sha256": sha256(path), "bytes": os.path.getsize(path)}


def atomic_write_text(path: str, text: str) -> None:
    tmp = path + ".tmp%d" % os.getpid()
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def write_json(path: str, obj: Any) -> None:
    atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=False) + "\n")


def _fmt(v: float) -> str:
    return repr(float(v)) if np.isfinite(v) else "nan"


def write_poses(path: str, acqs: List[Dict[str, Any]]) -> None:
    lines = [",".join(POSE_COLUMNS)]
    for a in acqs:
        p, q = a["p"], a["q"]
        lines.append(",".join([str(a["frame"]), "%.6f" % a["t"], "%.6f" % p[0], "%.6f" % p[1], "%.6f" % p[2],
                               "%.9f" % q[0], "%.9f" % q[1], "%.9f" % q[2], "%.9f" % q[3],
                               "%.6f" % a["pan"], "%.6f" % a["tilt"]]))
    atomic_write_text(path, "\n".join(lines) + "\n")


def write_rocks(path: str, pop: Dict[str, Any], min_diameter: float = 0.2) -> int:
    sel = np.nonzero(pop["diameter"] >= min_diameter)[0]
    lines = [",".join(ROCK_COLUMNS)]
    for i, k in enumerate(sel):
        lines.append("%d,%.4f,%.4f,%.4f,%.4f,%.4f" % (i + 1, pop["x"][k], pop["y"][k], pop["z"][k],
                                                    pop["diameter"][k], pop["height"][k]))
    atomic_write_text(path, "\n".join(lines) + "\n")
    return len(sel)


def georef(half_x: float, half_y: float, res: float, w: int, h: int) -> Dict[str, Any]:
    return {"x0": -half_x, "y0": half_y, "resolution_m": res, "width": w, "height": h}


class Manifest:
    """The dataset's manifest.json, kept on disk after every step."""

    def __init__(self, root: str, spec: Dict[str, Any], blender_version: str):
        self.root = root
        self.path = os.path.join(root, "manifest.json")
        self.data: Dict[str, Any] = {
            "format": FORMAT, "format_version": FORMAT_VERSION, "name": spec["name"], "seed": spec["seed"],
            "scene": spec, "generator": {"version": __version__, "blender": blender_version},
            "frame_count": 0, "files": {}, "timings": {}, "stats": {}, "complete": False,
        }

    @staticmethod
    def load_previous(root: str) -> Optional[Dict[str, Any]]:
        p = os.path.join(root, "manifest.json")
        if not os.path.isfile(p):
            return None
        try:
            with open(p) as f:
                return json.load(f)
        except (OSError, json.JSONDecodeError):
            return None

    def verified(self, previous: Optional[Dict[str, Any]], rel_paths: Iterable[str]) -> bool:
        """True when every path is listed in the previous manifest and matches size and SHA-256."""
        if not previous:
            return False
        files = previous.get("files", {})
        for rel in rel_paths:
            e = files.get(rel)
            full = os.path.join(self.root, rel)
            if not e or not os.path.isfile(full) or os.path.getsize(full) != e.get("bytes"):
                return False
            if sha256(full) != e.get("sha256"):
                return False
        for rel in rel_paths:
            self.data["files"][rel] = files[rel]
        return True

    def add(self, rel_paths: Iterable[str]) -> None:
        for rel in rel_paths:
            self.data["files"][rel] = file_entry(os.path.join(self.root, rel))

    def save(self, complete: bool = False) -> None:
        self.data["complete"] = bool(complete)
        self.data["files"] = dict(sorted(self.data["files"].items()))
        write_json(self.path, self.data)

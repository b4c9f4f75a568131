"""Reading an ALPER dataset folder (docs/dataset-format.md), with the checks
of the C++ reader (core/dataset.cpp): what Dataset::Open refuses, Dataset()
refuses too, with the same file named in the message."""
import math
import os
from dataclasses import dataclass, field
from typing import List

import numpy as np

from . import jsonutil
from .csvutil import CsvTable
from .errors import Error
from .exr import read_exr
from .georef import Georef, MAX_COORDINATE_M, Raster
from .images import read_png

FORMAT_VERSION = 1
MAX_FRAMES = 1000000
PTU_MATCH_DEG = 1e-6
UNIT_QUATERNION_TOLERANCE = 1e-6

POSE_COLUMNS = ("frame", "t", "x", "y", "z", "qw", "qx", "qy", "qz", "pan", "tilt")
ROCK_COLUMNS = ("id", "x", "y", "z", "diameter_m", "height_m")
POSE_DTYPE = np.dtype([("frame", np.int64)] + [(c, np.float64) for c in POSE_COLUMNS[1:]])
ROCK_DTYPE = np.dtype([("id", np.int64)] + [(c, np.float64) for c in ROCK_COLUMNS[1:]])

MANIFEST = "manifest.json"
ORTHO = "orbital/ortho.png"
ORTHO_INFO = "orbital/ortho.json"
DTM = "orbital/dtm.exr"
DTM_INFO = "orbital/dtm.json"
ROCKS = "orbital/rocks.csv"
CALIB = "rover/calib.json"
POSES = "rover/poses.csv"
ODOMETRY = "rover/odometry.csv"


def frame_dir(frame):
    return "rover/frames/%06d" % frame


def left_path(frame):
    return frame_dir(frame) + "/left.png"


def right_path(frame):
    return frame_dir(frame) + "/right.png"


def depth_path(frame):
    return frame_dir(frame) + "/depth.exr"


# ------------------------------------------------------------------ geometry

def quaternion_to_matrix(qw, qx, qy, qz):
    """3x3 rotation of a quaternion (normalised first, as Pose3 does)."""
    n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    w, x, y, z = qw / n, qx / n, qy / n, qz / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def pose_matrix(row):
    """4x4 `world_from_rover` of one row of `poses` or `odometry`."""
    m = np.eye(4)
    m[:3, :3] = quaternion_to_matrix(row["qw"], row["qx"], row["qy"], row["qz"])
    m[:3, 3] = (row["x"], row["y"], row["z"])
    return m


def yaw_rad(row):
    """Heading of the rover x axis on the ground plane, rad from +x (east)."""
    r = quaternion_to_matrix(row["qw"], row["qx"], row["qy"], row["qz"])
    return math.atan2(r[1, 0], r[0, 0])


# --------------------------------------------------------------- calibration

@dataclass(frozen=True)
class CameraModel:
    width: int           # px
    height: int          # px
    fx: float            # px
    fy: float            # px
    cx: float            # px, pixel centres on integers
    cy: float            # px
    baseline_m: float    # left to right optical centre
    rectified: bool

    def K(self):
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])

    def project(self, points_in_camera):
        """Pixels (N x 2) of points (N x 3) in the left camera frame, z > 0."""
        p = np.asarray(points_in_camera, dtype=np.float64)
        return np.stack([self.fx * p[..., 0] / p[..., 2] + self.cx,
                         self.fy * p[..., 1] / p[..., 2] + self.cy], axis=-1)

    def unproject(self, u, v, z):
        """Points (..., 3) in the left camera frame at planar depth z of pixels (u, v)."""
        u, v, z = (np.asarray(a, dtype=np.float64) for a in (u, v, z))
        return np.stack([(u - self.cx) / self.fx * z, (v - self.cy) / self.fy * z, z], axis=-1)


@dataclass(frozen=True)
class PtuSetting:
    pan_deg: float
    tilt_deg: float
    rover_from_camera: np.ndarray  # 4x4, left camera (OpenCV frame) in the rover frame


@dataclass(frozen=True)
class Calibration:
    camera: CameraModel
    ptu: List[PtuSetting]

    def find(self, pan_deg, tilt_deg):
        """The PTU setting with this pan/tilt (within 1e-6 deg), or None."""
        for s in self.ptu:
            if abs(s.pan_deg - pan_deg) <= PTU_MATCH_DEG and abs(s.tilt_deg - tilt_deg) <= PTU_MATCH_DEG:
                return s
        return None


def read_calibration(path):
    j = jsonutil.load_json(path)
    g = lambda key, kind: jsonutil.get(j, key, path, kind)  # noqa: E731
    cam = CameraModel(width=g("width", "int"), height=g("height", "int"), fx=g("fx", "number"),
                      fy=g("fy", "number"), cx=g("cx", "number"), cy=g("cy", "number"),
                      baseline_m=g("baseline_m", "number"), rectified=g("rectified", "bool"))
    if cam.width <= 0 or cam.height <= 0:
        raise Error("%s: width and height must be positive" % path)
    if not (cam.fx > 0 and cam.fy > 0):
        raise Error("%s: fx and fy must be positive" % path)
    if not cam.baseline_m > 0:
        raise Error("%s: key 'baseline_m' must be positive" % path)
    if not cam.rectified:
        raise Error("%s: key 'rectified' is false; the stereo pipeline needs rectified pairs" % path)
    ptu = j.get("ptu")
    if not isinstance(ptu, list) or not ptu:
        raise Error("%s: key 'ptu' must be a non-empty array of PTU settings" % path)
    settings = []
    for i, e in enumerate(ptu):
        where = "%s: ptu[%d]" % (path, i)
        pan = jsonutil.get(e, "pan_deg", where, "number")
        tilt = jsonutil.get(e, "tilt_deg", where, "number")
        mat = e.get("rover_from_camera")
        if not isinstance(mat, list) or len(mat) != 4:
            raise Error("%s: key 'rover_from_camera' must be a 4x4 array of rows" % where)
        t = np.zeros((4, 4))
        for r, row in enumerate(mat):
            if not isinstance(row, list) or len(row) != 4:
                raise Error("%s: rover_from_camera row %d must hold 4 numbers" % (where, r))
            for c, v in enumerate(row):
                if not isinstance(v, (int, float)) or isinstance(v, bool):
                    raise Error("%s: rover_from_camera[%d][%d] must be a number" % (where, r, c))
                t[r, c] = v
        rot = t[:3, :3]
        if np.linalg.norm(rot @ rot.T - np.eye(3)) > 1e-6 or abs(np.linalg.det(rot) - 1) > 1e-6:
            raise Error("%s: rover_from_camera is not a rigid transform (rotation not orthonormal)" % where)
        # The C++ reader keeps only the rigid part (Pose3::FromMatrix).
        t[3] = (0, 0, 0, 1)
        settings.append(PtuSetting(pan, tilt, t))
    return Calibration(cam, settings)


# ---------------------------------------------------------------- CSV files

def _require_coordinate(v, table, row, column):
    if not abs(v) <= MAX_COORDINATE_M:
        raise Error("%s: column '%s' = %r, expected within +-1e7 m" % (table.where(row), column, v))


def _finite_floats(table, row, columns, count):
    """Columns 1..count of a row as floats, each refused unless finite."""
    v = [table.get_float(row, c) for c in range(1, count + 1)]
    for c, x in enumerate(v, start=1):
        if not math.isfinite(x):
            raise Error("%s: column '%s' must be finite" % (table.where(row), columns[c]))
    return v


def read_poses(path):
    """poses.csv or odometry.csv as a structured array of POSE_DTYPE."""
    t = CsvTable.read(path)
    t.require_columns(POSE_COLUMNS)
    out = np.zeros(len(t.rows), dtype=POSE_DTYPE)
    for r in range(len(t.rows)):
        frame = t.get_int(r, 0)
        if frame != r:
            raise Error("%s: frame %d, expected %d (frames 0..N-1 in order)" % (t.where(r), frame, r))
        v = _finite_floats(t, r, POSE_COLUMNS, 10)
        for c in (2, 3, 4):
            _require_coordinate(v[c - 1], t, r, POSE_COLUMNS[c])
        norm = math.sqrt(sum(q * q for q in v[4:8]))
        if abs(norm - 1.0) > UNIT_QUATERNION_TOLERANCE:
            raise Error("%s: quaternion norm %r, expected 1 (within 1e-6)" % (t.where(r), norm))
        out[r] = tuple([frame] + v)
    return out


def read_rocks(path):
    """rocks.csv as a structured array of ROCK_DTYPE."""
    t = CsvTable.read(path)
    t.require_columns(ROCK_COLUMNS)
    out = np.zeros(len(t.rows), dtype=ROCK_DTYPE)
    ids = set()
    for r in range(len(t.rows)):
        rid = t.get_int(r, 0)
        if rid in ids:
            raise Error("%s: duplicate rock id %d" % (t.where(r), rid))
        ids.add(rid)
        v = _finite_floats(t, r, ROCK_COLUMNS, 5)
        for c in (1, 2, 3):
            _require_coordinate(v[c - 1], t, r, ROCK_COLUMNS[c])
        if not v[3] > 0:
            raise Error("%s: diameter_m must be positive" % t.where(r))
        out[r] = tuple([rid] + v)
    return out


# ----------------------------------------------------------------- sidecars

@dataclass(frozen=True)
class OrthoInfo:
    georef: Georef
    sun_elevation_deg: float
    sun_azimuth_deg: float   # clockwise from north
    gsd_blur_px: float
    noise_sigma_dn: float

    def direction_to_sun(self):
        """Unit vector towards the sun in the world frame."""
        el, az = math.radians(self.sun_elevation_deg), math.radians(self.sun_azimuth_deg)
        return np.array([math.sin(az) * math.cos(el), math.cos(az) * math.cos(el), math.sin(el)])


def read_georef(path):
    return Georef.from_json(jsonutil.load_json(path), path)


def read_ortho_info(path):
    j = jsonutil.load_json(path)
    g = Georef.from_json(j, path)
    el = jsonutil.get(j, "sun.elevation_deg", path, "number")
    az = jsonutil.get(j, "sun.azimuth_deg", path, "number")
    if not 0 <= el <= 90:
        raise Error("%s: key 'sun.elevation_deg' must be in [0, 90], got %r" % (path, el))
    if not 0 <= az < 360:
        raise Error("%s: key 'sun.azimuth_deg' must be in [0, 360), got %r" % (path, az))
    blur = jsonutil.get(j, "gsd_blur_px", path, "number", default=0.0)
    noise = jsonutil.get(j, "noise_sigma_dn", path, "number", default=0.0)
    for key, v in (("gsd_blur_px", blur), ("noise_sigma_dn", noise)):
        if not (v >= 0 and math.isfinite(v)):
            raise Error("%s: key '%s' must be a finite number >= 0, got %r" % (path, key, v))
    return OrthoInfo(g, el, az, blur, noise)


# ----------------------------------------------------------------- manifest

def parse_manifest(m, path):
    """Checks a manifest as Dataset::Open does; returns it."""
    if not isinstance(m, dict):
        raise Error("%s: expected a JSON object" % path)
    fmt = jsonutil.get(m, "format", path, "string")
    if fmt != "alper-dataset":
        raise Error('%s: key \'format\' must be "alper-dataset", got "%s"' % (path, fmt))
    version = jsonutil.get(m, "format_version", path, "int")
    if version != FORMAT_VERSION:
        raise Error("%s: format_version %d is not supported (this reader reads version %d)" %
                    (path, version, FORMAT_VERSION))
    jsonutil.get(m, "name", path, "string")
    jsonutil.get(m, "seed", path, "int", int_range=jsonutil.INT64)
    if not isinstance(m.get("scene"), dict):
        raise Error("%s: key 'scene' must be an object" % path)
    jsonutil.get(m, "generator.version", path, "string")
    jsonutil.get(m, "generator.blender", path, "string")
    n = jsonutil.get(m, "frame_count", path, "int")
    if not 0 <= n <= MAX_FRAMES:
        raise Error("%s: key 'frame_count' must be in [0, %d], got %d" % (path, MAX_FRAMES, n))
    for key in ("files", "timings"):
        if not isinstance(m.get(key), dict):
            raise Error("%s: key '%s' must be an object" % (path, key))
    if not jsonutil.get(m, "complete", path, "bool"):
        raise Error("%s: the dataset is not complete (generation unfinished or interrupted)" % path)
    return m


# ------------------------------------------------------------------ dataset

@dataclass(frozen=True)
class Frame:
    """One acquisition; its images are read when asked for."""
    dataset: "Dataset" = field(repr=False)
    index: int

    @property
    def pose(self):
        """Ground-truth row of `poses` (fields of POSE_DTYPE)."""
        return self.dataset.poses[self.index]

    @property
    def odometry(self):
        return self.dataset.odometry[self.index]

    @property
    def t(self):
        return float(self.pose["t"])

    @property
    def ptu(self):
        return self.dataset.ptu(self.index)

    def left(self):
        return self.dataset.left(self.index)

    def right(self):
        return self.dataset.right(self.index)

    def depth(self):
        return self.dataset.depth(self.index)


class Dataset:
    """A complete dataset, opened for reading: the manifest, calibration,
    poses, odometry, rocks and the sidecars are read and checked here; the
    images, depth maps and orbital rasters when asked for."""

    def __init__(self, path):
        path = os.fspath(path)
        if not os.path.isdir(path):
            raise Error("%s: dataset folder not found" % path)
        self.dir = path
        manifest_path = self.path(MANIFEST)
        self.manifest = parse_manifest(jsonutil.load_json(manifest_path), manifest_path)
        self.name = self.manifest["name"]
        self.calib = read_calibration(self.path(CALIB))
        self.poses = read_poses(self.path(POSES))
        self.odometry = read_poses(self.path(ODOMETRY))
        self.rocks = read_rocks(self.path(ROCKS))
        self.ortho_info = read_ortho_info(self.path(ORTHO_INFO))
        self.dtm_georef = read_georef(self.path(DTM_INFO))
        if len(self.poses) != self.manifest["frame_count"]:
            raise Error("%s: %d frames, the manifest says %d" %
                        (self.path(POSES), len(self.poses), self.manifest["frame_count"]))
        if len(self.odometry) != len(self.poses):
            raise Error("%s: %d frames, poses.csv has %d" %
                        (self.path(ODOMETRY), len(self.odometry), len(self.poses)))
        for rel, table in ((POSES, self.poses), (ODOMETRY, self.odometry)):
            for p in table:
                if self.calib.find(p["pan"], p["tilt"]) is None:
                    raise Error("%s: frame %d: pan/tilt %r/%r has no entry in calib.json" %
                                (self.path(rel), p["frame"], float(p["pan"]), float(p["tilt"])))
        self.frames = [Frame(self, i) for i in range(len(self.poses))]

    def __repr__(self):
        return "Dataset(%r: %d frames)" % (self.dir, self.frame_count)

    @property
    def frame_count(self):
        return len(self.poses)

    @property
    def camera(self):
        return self.calib.camera

    @property
    def ortho_georef(self):
        return self.ortho_info.georef

    def path(self, relative):
        return os.path.join(self.dir, relative)

    def ptu(self, frame):
        """The PTU setting of a frame (checked to exist when opened)."""
        p = self.poses[self._frame(frame)]
        return self.calib.find(p["pan"], p["tilt"])

    def world_from_camera(self, frame, world_from_rover=None):
        """4x4 pose of a frame's left camera; from its ground-truth pose
        unless another `world_from_rover` (4x4) is given."""
        if world_from_rover is None:
            world_from_rover = pose_matrix(self.poses[self._frame(frame)])
        return np.asarray(world_from_rover) @ self.ptu(frame).rover_from_camera

    def _frame(self, frame):
        if not isinstance(frame, (int, np.integer)) or not 0 <= frame < self.frame_count:
            raise IndexError("%s: frame %r, expected 0..%d" % (self.dir, frame, self.frame_count - 1))
        return int(frame)

    def _frame_image(self, img, path):
        cam = self.calib.camera
        if img.shape != (cam.height, cam.width):
            raise Error("%s: %dx%d px, calib.json says %dx%d" %
                        (path, img.shape[1], img.shape[0], cam.width, cam.height))
        return img

    def left(self, frame):
        """8-bit grey left image (H x W uint8)."""
        p = self.path(left_path(self._frame(frame)))
        return self._frame_image(read_png(p, np.uint8), p)

    def right(self, frame):
        p = self.path(right_path(self._frame(frame)))
        return self._frame_image(read_png(p, np.uint8), p)

    def depth(self, frame):
        """Planar depth (camera z, m) of the left camera, H x W float32, NaN
        where the ray hits nothing."""
        p = self.path(depth_path(self._frame(frame)))
        return self._frame_image(read_exr(p), p)

    def ortho(self):
        """The orthoimage, H x W uint16, row 0 north (georef: ortho_georef)."""
        p = self.path(ORTHO)
        img = read_png(p, np.uint16)
        g = self.ortho_info.georef
        if img.shape != (g.height, g.width):
            raise Error("%s: %dx%d px, ortho.json says %dx%d" % (p, img.shape[1], img.shape[0], g.width, g.height))
        return img

    def dtm(self):
        """The DTM as a Raster (heights in m, row 0 north)."""
        p = self.path(DTM)
        data = read_exr(p)
        g = self.dtm_georef
        if data.shape != (g.height, g.width):
            raise Error("%s: %dx%d px, dtm.json says %dx%d" % (p, data.shape[1], data.shape[0], g.width, g.height))
        return Raster(g, data)

"""North-up raster georeferencing (docs/dataset-format.md, core/raster.h).

The centre of pixel (col, row) is at x = x0 + (col + 0.5) res,
y = y0 - (row + 0.5) res: (x0, y0) is the north-west corner of the raster,
row 0 its northern edge, integer pixel coordinates are pixel centres.
"""
from dataclasses import dataclass

import numpy as np

from . import jsonutil
from .errors import Error

MIN_RESOLUTION_M, MAX_RESOLUTION_M = 1e-4, 1e4
MAX_SIDE_PX = 100000
MAX_PIXELS = 1000000000
MAX_COORDINATE_M = 1e7


@dataclass(frozen=True)
class Georef:
    x0: float            # m, west edge of column 0
    y0: float            # m, north edge of row 0
    resolution_m: float  # m per pixel
    width: int           # px
    height: int          # px

    def pixel_to_world(self, col, row):
        """World (x, y) of continuous pixel coordinates; scalars or arrays."""
        col, row = _scalar_or_array(col), _scalar_or_array(row)
        return (self.x0 + (col + 0.5) * self.resolution_m, self.y0 - (row + 0.5) * self.resolution_m)

    def world_to_pixel(self, x, y):
        """Continuous pixel (col, row) of a world point; scalars or arrays."""
        x, y = _scalar_or_array(x), _scalar_or_array(y)
        return ((x - self.x0) / self.resolution_m - 0.5, (self.y0 - y) / self.resolution_m - 0.5)

    def contains(self, x, y):
        """Whether (x, y) lies inside the raster's extent; scalars or arrays."""
        x, y = _scalar_or_array(x), _scalar_or_array(y)
        return (x >= self.x0) & (x < self.x1) & (y <= self.y0) & (y > self.y1)

    @property
    def x1(self):
        """East edge (m)."""
        return self.x0 + self.width * self.resolution_m

    @property
    def y1(self):
        """South edge (m)."""
        return self.y0 - self.height * self.resolution_m

    def validate(self, what):
        if not MIN_RESOLUTION_M <= self.resolution_m <= MAX_RESOLUTION_M:
            raise Error("%s: resolution_m must be in [1e-4, 1e4] m, got %r" % (what, self.resolution_m))
        if not (1 <= self.width <= MAX_SIDE_PX and 1 <= self.height <= MAX_SIDE_PX
                and self.width * self.height <= MAX_PIXELS):
            raise Error("%s: width and height must be in [1, 100000] px with at most 1e9 pixels, got %d x %d" %
                        (what, self.width, self.height))
        if not (abs(self.x0) <= MAX_COORDINATE_M and abs(self.y0) <= MAX_COORDINATE_M):
            raise Error("%s: x0 and y0 must be within +-1e7 m, got %r, %r" % (what, self.x0, self.y0))

    @classmethod
    def from_json(cls, obj, source):
        """The georef keys of a sidecar (x0, y0, resolution_m, width, height);
        `source` names the file in errors."""
        g = cls(x0=jsonutil.get(obj, "x0", source, "number"),
                y0=jsonutil.get(obj, "y0", source, "number"),
                resolution_m=jsonutil.get(obj, "resolution_m", source, "number"),
                width=jsonutil.get(obj, "width", source, "int"),
                height=jsonutil.get(obj, "height", source, "int"))
        g.validate(source)
        return g

    def to_json(self):
        return {"x0": self.x0, "y0": self.y0, "resolution_m": self.resolution_m,
                "width": self.width, "height": self.height}


def _scalar_or_array(v):
    return v if isinstance(v, (int, float)) else np.asarray(v, dtype=np.float64)


def sample_bilinear(image, col, row):
    """Bilinear value of a float image at continuous pixel coordinates (pixel
    centres on integers), as core/raster.cpp: NaN outside the image or when a
    neighbour used with non-zero weight is NaN. Scalars or arrays."""
    image = np.asarray(image)
    col = np.asarray(col, dtype=np.float64)
    row = np.asarray(row, dtype=np.float64)
    rows, cols = image.shape
    inside = (col >= 0) & (row >= 0) & (col <= cols - 1) & (row <= rows - 1)
    c = np.where(inside, col, 0.0)
    r = np.where(inside, row, 0.0)
    c0 = np.minimum(c.astype(np.int64), cols - 1)
    r0 = np.minimum(r.astype(np.int64), rows - 1)
    fc, fr = c - c0, r - r0
    c1 = np.where(fc > 0, c0 + 1, c0)
    r1 = np.where(fr > 0, r0 + 1, r0)
    at = lambda rr, cc: image[rr, cc].astype(np.float64)  # noqa: E731
    v = ((1 - fc) * (1 - fr) * at(r0, c0) + fc * (1 - fr) * at(r0, c1) +
         (1 - fc) * fr * at(r1, c0) + fc * fr * at(r1, c1))
    v = np.where(inside, v, np.nan).astype(np.float32)
    return float(v) if v.ndim == 0 else v


@dataclass
class Raster:
    """A float raster in the world frame (NaN is no-data): `data` is
    height x width, row 0 north."""
    georef: Georef
    data: np.ndarray

    def sample_bilinear(self, x, y):
        """Bilinear value at world points (NaN outside or next to NaN)."""
        col, row = self.georef.world_to_pixel(x, y)
        return sample_bilinear(self.data, col, row)

    def sample_nearest(self, x, y):
        """Nearest pixel's value at world points (NaN outside)."""
        col, row = self.georef.world_to_pixel(x, y)
        # std::lround rounds halves away from zero; np.round would round to even.
        c = np.asarray(np.sign(col) * np.floor(np.abs(col) + 0.5), dtype=np.float64)
        r = np.asarray(np.sign(row) * np.floor(np.abs(row) + 0.5), dtype=np.float64)
        ok = (c >= 0) & (r >= 0) & (c < self.georef.width) & (r < self.georef.height)
        ci = np.where(ok, c, 0).astype(np.int64)
        ri = np.where(ok, r, 0).astype(np.int64)
        v = np.where(ok, self.data[ri, ci], np.nan).astype(np.float32)
        return float(v) if v.ndim == 0 else v

"""Terrain heightfields (numpy only): flat, hilly, cratered, user heightmap.

``Terrain.height(x, y)`` is the true surface z (m) in the world frame, without
rocks; the mesh, the DTM, the rock placement and the rover poses all sample
this one function.

Crater profile (fresh, after Pike 1977 / Melosh 1989 simple craters), with
R = D/2 and rho = r/R:

    inside  (rho <= 1): z = h_rim - d + d * rho^2           (parabolic bowl)
    outside (rho >  1): z = h_rim * rho^-3                  (ejecta blanket)

d = depth_ratio * D (rim-to-floor), h_rim = rim_ratio * D. The ejecta is
tapered to zero between 3R and 4R. A degraded crater (degradation s in
(0, 1]) has d * (1 - 0.7 s), h_rim * (1 - 0.8 s), and a bowl that meets the
rim with zero slope: z = h_rim - d * (1 - rho^2)^(1 + s).
"""
from __future__ import annotations

import math
from typing import Any, Dict, Optional

import numpy as np

from .noise import Fbm
from .rng import stream


def truncated_power_law(rng: np.random.Generator, n: int, b: float, dmin: float, dmax: float) -> np.ndarray:
    """Draw n diameters with cumulative law N(>=D) ~ D^-b on [dmin, dmax]."""
    u = rng.uniform(0, 1, n)
    a0, a1 = dmin ** -b, dmax ** -b
    return (a0 - u * (a0 - a1)) ** (-1.0 / b)


def mean_square_power_law(b: float, dmin: float, dmax: float) -> float:
    """E[D^2] of the truncated power law (pdf ~ D^-(b+1))."""
    norm = (dmin ** -b - dmax ** -b) / b
    if abs(b - 2.0) < 1e-9:
        m2 = math.log(dmax / dmin)
    else:
        m2 = (dmax ** (2 - b) - dmin ** (2 - b)) / (2 - b)
    return m2 / norm


class Terrain:
    def __init__(self, spec: Dict[str, Any]):
        t = spec["terrain"]
        seed = spec["seed"]
        self.spec = spec
        self.half_x = t["size_x_m"] / 2
        self.half_y = t["size_y_m"] / 2
        self.relief = t["relief"]
        mr = t["micro_relief"]
        fine = t["mesh"]["fine_spacing_m"]
        n_micro = max(1, int(math.floor(math.log2(max(mr["wavelength_m"] / (4 * fine), 1.0)))) + 1)
        self.micro = Fbm(stream(seed, "micro"), mr["wavelength_m"], n_micro, 0.6)
        self.micro.normalise_rms(self.half_x, self.half_y, 384)
        self.micro_amp = mr["amplitude_m"]
        self.hills = None
        self.hills_amp = 0.0
        h = t["hills"]
        if self.relief == "hilly":
            self.hills_amp = h["amplitude_m"]
        elif self.relief == "cratered":
            self.hills_amp = t["craters"]["background_amplitude_m"]
        if self.hills_amp > 0:
            self.hills = Fbm(stream(seed, "hills"), h["wavelength_m"], h["octaves"], h["persistence"])
            self.hills.normalise_rms(self.half_x, self.half_y)
        self.craters = np.zeros((0, 6))  # x, y, D, depth, rim, degradation
        if self.relief == "cratered":
            self.craters = self._make_craters(stream(seed, "craters"))
            self._ease_path_craters()
        self.hmap = None
        if self.relief == "heightmap":
            from .images import read_heightmap
            hm = t["heightmap"]
            self.hmap = read_heightmap(hm["path"]) * hm["scale_m"] + hm["offset_m"]

    # -- craters -------------------------------------------------------
    def _make_craters(self, rng: np.random.Generator) -> np.ndarray:
        c = self.spec["terrain"]["craters"]
        area = 4 * self.half_x * self.half_y
        ed2 = mean_square_power_law(c["sfd_slope"], c["diameter_min_m"], c["diameter_max_m"])
        expected = c["coverage"] * area / (math.pi / 4 * ed2)
        n = int(rng.poisson(expected)) if expected > 0 else 0
        d = truncated_power_law(rng, n, c["sfd_slope"], c["diameter_min_m"], c["diameter_max_m"])
        x = rng.uniform(-self.half_x, self.half_x, n)
        y = rng.uniform(-self.half_y, self.half_y, n)
        degraded = rng.uniform(0, 1, n) < c["degraded_fraction"]
        s = np.where(degraded, rng.uniform(0.3, 1.0, n), 0.0)
        depth = c["depth_ratio"] * d * (1 - 0.7 * s)
        rim = c["rim_ratio"] * d * (1 - 0.8 * s)
        order = np.argsort(-d, kind="stable")  # big (old) first
        return np.stack([x, y, d, depth, rim, s], axis=1)[order]

    def _ease_path_craters(self) -> None:
        """Make the craters near the rover's path no steeper than craters.max_path_wall_slope_deg.

        The profile is linear in (depth, rim) for a given degradation, so
        scaling both scales every slope of the crater by the same factor.
        Craters overlapping one another may still add up to a steeper slope:
        the rover's tilt check (trajectory.check_tilt) has the last word.
        """
        from .trajectory import plan_path  # the path depends on the spec only

        c = self.spec["terrain"]["craters"]
        if len(self.craters) == 0:
            return
        poly = plan_path(self.spec)[::10]  # 10 cm
        limit = math.tan(math.radians(c["max_path_wall_slope_deg"]))
        rho = np.linspace(0.0, 4.0, 801)
        for k, (cx, cy, d, depth, rim, s) in enumerate(self.craters):
            radius = d / 2
            if np.min(np.hypot(poly[:, 0] - cx, poly[:, 1] - cy)) > 2 * radius + 1.0:
                continue
            z = self.crater_profile(rho, depth, rim, s)
            steepest = np.max(np.abs(np.diff(z))) / ((rho[1] - rho[0]) * radius)
            if steepest > limit:
                self.craters[k, 3] *= limit / steepest
                self.craters[k, 4] *= limit / steepest

    @staticmethod
    def crater_profile(rho: np.ndarray, depth: float, rim: float, s: float) -> np.ndarray:
        """Height relative to the pre-impact surface at normalised radius rho = r/R."""
        rho = np.asarray(rho, dtype=np.float64)
        out = np.empty_like(rho)
        inside = rho <= 1
        ri = rho[inside]
        if s <= 0:
            out[inside] = rim - depth + depth * ri * ri
        else:
            out[inside] = rim - depth * (1 - ri * ri) ** (1 + s)
        ro = rho[~inside]
        taper = np.clip(4.0 - ro, 0.0, 1.0)
        taper = taper * taper * (3 - 2 * taper)
        out[~inside] = rim * ro ** -3 * taper
        return out

    def crater_height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        out = np.zeros(x.shape)
        if len(self.craters) == 0:
            return out
        xf = x.ravel()
        yf = y.ravel()
        of = out.ravel()
        order = np.argsort(xf, kind="stable")
        xs = xf[order]
        for cx, cy, d, depth, rim, s in self.craters:
            reach = 2.0 * d  # 4 R
            i0, i1 = np.searchsorted(xs, [cx - reach, cx + reach])
            if i1 <= i0:
                continue
            idx = order[i0:i1]
            dy = yf[idx] - cy
            m = np.abs(dy) < reach
            idx = idx[m]
            rho = np.hypot(xf[idx] - cx, yf[idx] - cy) / (d / 2)
            m = rho < 4.0
            idx = idx[m]
            of[idx] += self.crater_profile(rho[m], depth, rim, s)
        return of.reshape(x.shape)

    # -- heightmap ----------------------------------------------------------
    def _hmap_height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        h, w = self.hmap.shape
        col = (x + self.half_x) / (2 * self.half_x) * w - 0.5
        row = (self.half_y - y) / (2 * self.half_y) * h - 0.5
        col = np.clip(col, 0, w - 1)
        row = np.clip(row, 0, h - 1)
        c0 = np.minimum(np.floor(col).astype(np.int64), w - 2) if w > 1 else np.zeros_like(col, dtype=np.int64)
        r0 = np.minimum(np.floor(row).astype(np.int64), h - 2) if h > 1 else np.zeros_like(row, dtype=np.int64)
        fc = col - c0
        fr = row - r0
        c1 = np.minimum(c0 + 1, w - 1)
        r1 = np.minimum(r0 + 1, h - 1)
        hm = self.hmap
        top = hm[r0, c0] * (1 - fc) + hm[r0, c1] * fc
        bot = hm[r1, c0] * (1 - fc) + hm[r1, c1] * fc
        return top * (1 - fr) + bot * fr

    # -- the surface ----------------------------------------------------------
    def height(self, x: Any, y: Any, micro: bool = True) -> np.ndarray:
        """The true surface z at (x, y)."""
        return self.height_band_limited(x, y, 0.0, micro)

    def height_band_limited(self, x: Any, y: Any, min_wavelength: float, micro: bool = True) -> np.ndarray:
        """The surface without noise octaves shorter than min_wavelength (for coarse mesh levels)."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        x, y = np.broadcast_arrays(x, y)
        z = np.zeros(x.shape)
        if self.hills is not None:
            z += self.hills_amp * self.hills(x, y, min_wavelength)
        if len(self.craters):
            z += self.crater_height(x, y)
        if self.hmap is not None:
            z += self._hmap_height(x, y)
        if micro and self.micro_amp > 0:
            z += self.micro_amp * self.micro(x, y, min_wavelength)
        return z

    def gradient(self, x: np.ndarray, y: np.ndarray, h: float = 0.01):
        """Central-difference gradient (dz/dx, dz/dy) of the surface."""
        gx = (self.height(x + h, y) - self.height(x - h, y)) / (2 * h)
        gy = (self.height(x, y + h) - self.height(x, y - h)) / (2 * h)
        return gx, gy

    def raster(self, res: float, micro: bool = True) -> np.ndarray:
        """Heights at the pixel centres of a north-up raster of pixel size res (row 0 = north)."""
        w = int(round(2 * self.half_x / res))
        h = int(round(2 * self.half_y / res))
        xs = -self.half_x + (np.arange(w) + 0.5) * res
        ys = self.half_y - (np.arange(h) + 0.5) * res
        X, Y = np.meshgrid(xs, ys)
        return self.height(X, Y, micro=micro)

"""Multi-scale soil albedo, computed per terrain vertex (numpy only).

The soil colour is a mix of the soil and dust colours driven by large
(~18 m) and medium (~2.5 m) noise, modulated in brightness by the medium
noise. Octaves shorter than 0.5 m (twice the coarse spacing) are left out
everywhere, so the per-vertex texture does not depend on the mesh level; the
shader adds the decimetre and centimetre texture on top.
All noise is hash-based and non-periodic (see noise.py).
"""
from __future__ import annotations

from typing import Any, Dict

import numpy as np

from .noise import Fbm
from .rng import stream


class SoilAlbedo:
    def __init__(self, spec: Dict[str, Any]):
        s = spec["soil"]
        t = spec["terrain"]
        self.soil = np.array(s["color"])
        self.dust = np.array(s["dust_color"])
        self.var = s["albedo_variation"]
        self.dust_amount = s["dust_patches"]
        hx, hy = t["size_x_m"] / 2, t["size_y_m"] / 2
        seed = spec["seed"]
        self.big = Fbm(stream(seed, "albedo-big"), 18.0, 3, 0.5)
        self.mid = Fbm(stream(seed, "albedo-mid"), 2.5, 3, 0.55)
        for f in (self.big, self.mid):
            f.normalise_rms(hx, hy)

    def rgb(self, x: np.ndarray, y: np.ndarray, spacing: float) -> np.ndarray:
        """Linear RGB reflectance (N, 3) at points of a mesh with the given vertex spacing."""
        # the same band limit on every mesh level inside the terrain (no LOD-dependent texture)
        bl = max(2.0 * spacing, 0.5)
        big = self.big(x, y, bl)
        mid = self.mid(x, y, bl)
        dust = np.clip(0.5 + 0.45 * (big + 0.5 * mid), 0.0, 1.0)
        dust = dust * dust * (3 - 2 * dust) * self.dust_amount
        col = self.soil[None, :] * (1 - dust[:, None]) + self.dust[None, :] * dust[:, None]
        gain = 1.0 + self.var * 0.22 * mid
        return np.clip(col * np.maximum(gain, 0.1)[:, None], 0.0, 1.0)

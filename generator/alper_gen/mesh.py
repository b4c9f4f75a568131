"""Terrain mesh with distance-based levels of detail (numpy only).

The terrain (plus an apron of ``APRON_TILES`` tiles around it, so that the rover
sees a horizon instead of the terrain's edge) is cut into square tiles. A tile
within ``fine_radius_m`` of the trajectory gets the fine spacing, within
``mid_radius_m`` the mid spacing, else the coarse one; apron tiles are
coarser still. Cell counts are powers of two apart, so a border shared with a
coarser tile is stitched exactly: the finer tile's border vertices are moved
onto the coarser tile's straight edges (no cracks, no T-junction gaps).
Heights are band-limited per level: octaves of the micro-relief shorter than
four vertex spacings are left out of coarse tiles (they would alias).
"""
from __future__ import annotations

import math
from typing import Any, Dict, List, Tuple

import numpy as np

APRON_TILES = 12
APRON_SPACING_M = 2.0


def _path_dist_rect(path: np.ndarray, x0: float, y0: float, x1: float, y1: float) -> float:
    dx = np.maximum(np.maximum(x0 - path[:, 0], 0), path[:, 0] - x1)
    dy = np.maximum(np.maximum(y0 - path[:, 1], 0), path[:, 1] - y1)
    return float(np.min(np.hypot(dx, dy)))


def tile_levels(spec: Dict[str, Any], path: np.ndarray):
    """Tile grid geometry and per-tile cell counts."""
    t = spec["terrain"]
    m = t["mesh"]
    ntx = max(1, int(round(t["size_x_m"] / m["tile_m"])))
    nty = max(1, int(round(t["size_y_m"] / m["tile_m"])))
    tsx = t["size_x_m"] / ntx
    tsy = t["size_y_m"] / nty
    n_coarse = max(1, int(round(min(tsx, tsy) / m["coarse_spacing_m"])))
    n_mid = n_coarse * 2 ** max(0, int(round(math.log2(m["coarse_spacing_m"] / m["mid_spacing_m"]))))
    n_fine = n_mid * 2 ** max(0, int(round(math.log2(m["mid_spacing_m"] / m["fine_spacing_m"]))))
    n_apron = max(1, int(round(min(tsx, tsy) / APRON_SPACING_M)))
    while n_coarse % n_apron:
        n_apron -= 1
    A = APRON_TILES
    hx, hy = t["size_x_m"] / 2, t["size_y_m"] / 2
    path_s = path[::10]
    n = np.zeros((nty + 2 * A, ntx + 2 * A), dtype=np.int64)
    for j in range(nty + 2 * A):
        for i in range(ntx + 2 * A):
            x0 = -hx + (i - A) * tsx
            y0 = -hy + (j - A) * tsy
            if not (A <= i < ntx + A and A <= j < nty + A):
                n[j, i] = n_apron
                continue
            d = _path_dist_rect(path_s, x0, y0, x0 + tsx, y0 + tsy)
            n[j, i] = n_fine if d < m["fine_radius_m"] else (n_mid if d < m["mid_radius_m"] else n_coarse)
    return {"n": n, "tsx": tsx, "tsy": tsy, "x_origin": -hx - A * tsx, "y_origin": -hy - A * tsy,
            "levels": {"fine": n_fine, "mid": n_mid, "coarse": n_coarse, "apron": n_apron}}


_SIDES = {"s": (0, slice(None)), "n": (-1, slice(None)), "w": (slice(None), 0), "e": (slice(None), -1)}


def _stitch(terrain, X: np.ndarray, Y: np.ndarray, z: np.ndarray, n_self: int, n_nb: int, spacing_nb: float,
            side: str, z_ends) -> None:
    """Make one border of a tile's (n+1)x(n+1) height grid the coarser neighbour's straight edges.

    The edge nodes are evaluated with the neighbour's band limit, so they are
    the neighbour's own vertex heights.
    """
    if n_nb >= n_self:
        return
    r = n_self // n_nb
    sl = _SIDES[side]
    line = z[sl]
    nodes = terrain.height_band_limited(X[sl][::r], Y[sl][::r], 4 * spacing_nb)
    nodes[0], nodes[-1] = z_ends
    idx = np.arange(n_self + 1)
    line[:] = np.interp(idx, idx[::r], nodes)


def build(spec: Dict[str, Any], terrain, path: np.ndarray):
    """Vertices (V, 3) float32, quads (F, 4) int32, vertex albedo (V, 3) and level statistics."""
    lv = tile_levels(spec, path)
    n = lv["n"]
    tsx, tsy = lv["tsx"], lv["tsy"]
    ny, nx = n.shape
    fine_spacing = min(tsx, tsy) / lv["levels"]["fine"]
    # tile corners take the height of the coarsest tile that touches them
    pad = np.pad(n, 1, mode="edge")
    corner_n = np.minimum(np.minimum(pad[:-1, :-1], pad[:-1, 1:]), np.minimum(pad[1:, :-1], pad[1:, 1:]))
    CJ, CI = np.mgrid[0:ny + 1, 0:nx + 1]
    corner_z = np.zeros(corner_n.shape)
    for cells in set(corner_n.ravel().tolist()):
        m = corner_n == cells
        corner_z[m] = terrain.height_band_limited(lv["x_origin"] + CI[m] * tsx, lv["y_origin"] + CJ[m] * tsy,
                                                  4 * min(tsx, tsy) / cells)
    # group tiles by cell count so that each level's heights are evaluated in one call
    from .albedo import SoilAlbedo
    alb = SoilAlbedo(spec)
    verts: List[np.ndarray] = []
    quads: List[np.ndarray] = []
    colors: List[np.ndarray] = []
    base = 0
    counts = {}
    for cells in sorted(set(n.ravel().tolist()), reverse=True):
        tiles = np.argwhere(n == cells)
        counts[int(cells)] = len(tiles)
        g = np.arange(cells + 1) / cells
        gx, gy = np.meshgrid(g, g)  # row = y index
        X = lv["x_origin"] + (tiles[:, 1][:, None, None] + gx[None]) * tsx
        Y = lv["y_origin"] + (tiles[:, 0][:, None, None] + gy[None]) * tsy
        spacing = min(tsx, tsy) / cells
        Z = terrain.height_band_limited(X, Y, 4 * spacing)
        for k, (j, i) in enumerate(tiles):
            z = Z[k]
            c00, c01, c10, c11 = corner_z[j, i], corner_z[j, i + 1], corner_z[j + 1, i], corner_z[j + 1, i + 1]
            ends = {"s": (c00, c01), "n": (c10, c11), "w": (c00, c10), "e": (c01, c11)}
            for side, jj, ii, ok in (("s", j - 1, i, j > 0), ("n", j + 1, i, j < ny - 1),
                                     ("w", j, i - 1, i > 0), ("e", j, i + 1, i < nx - 1)):
                if ok and n[jj, ii] < cells:
                    _stitch(terrain, X[k], Y[k], z, cells, n[jj, ii], min(tsx, tsy) / n[jj, ii], side, ends[side])
            z[0, 0], z[0, -1], z[-1, 0], z[-1, -1] = c00, c01, c10, c11
        v = np.stack([X, Y, Z], axis=-1).reshape(-1, 3)
        idx = np.arange((cells + 1) ** 2).reshape(cells + 1, cells + 1)
        q = np.stack([idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]], axis=-1).reshape(-1, 4)
        offs = base + np.arange(len(tiles))[:, None, None] * (cells + 1) ** 2
        quads.append((q[None] + offs).reshape(-1, 4))
        verts.append(v)
        colors.append(alb.rgb(v[:, 0], v[:, 1], spacing))
        base += len(v)
    V = np.vstack(verts).astype(np.float32)
    Q = np.vstack(quads).astype(np.int32)
    C = np.vstack(colors).astype(np.float32)
    stats = {"vertices": int(len(V)), "quads": int(len(Q)), "tiles_per_cells": {str(k): v for k, v in counts.items()},
             "fine_spacing_m": fine_spacing}
    return V, Q, C, stats

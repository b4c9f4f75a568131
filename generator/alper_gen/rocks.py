"""Rock populations, sizes, non-overlapping placement and shapes (numpy only).

Size-frequency law (Golombek & Rapp 1997; Golombek et al. 2003): the
cumulative fractional area covered by rocks of diameter >= D is

    F_k(D) = k exp(-q D),   q = 1.79 + 0.152 / k    (D in metres)

so the number of rocks per m^2 with diameter in [D, D + dD] is

    n(D) dD = -dF/dD / (pi D^2 / 4) dD = (4 k q / pi) exp(-q D) / D^2 dD.

The main population (paper: 20 cm - 1 m) is set by its mean rock-to-rock
distance d, by default read as the mean nearest-neighbour distance: for a
planar Poisson process of density lambda that is 1 / (2 sqrt(lambda)), so
lambda = 1 / (4 d^2) rocks per m^2 (rocks.distance_meaning "spacing" reads it
as one rock per d^2 instead); k is the rock abundance whose n(D) integrates to lambda over
[D_min, D_max], and sizes are drawn from n(D) on that range. Gravel and
boulders use the same law (same q) on their own ranges with their own counts.
"""
from __future__ import annotations

import math
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from .rng import stream

GRAVEL_PROTOTYPES = 10


def golombek_q(k: float) -> float:
    return 1.79 + 0.152 / k


def number_density(k: float, dmin: float, dmax: float, n: int = 4000) -> float:
    """Rocks per m^2 with diameter in [dmin, dmax] for rock abundance k."""
    q = golombek_q(k)
    D = np.linspace(dmin, dmax, n)
    f = 4 * k * q / math.pi * np.exp(-q * D) / D ** 2
    return float(np.trapz(f, D))


def abundance_for_density(lam: float, dmin: float, dmax: float) -> float:
    """The rock abundance k whose law gives lam rocks per m^2 in [dmin, dmax] (bisection)."""
    lo, hi = 1e-7, 0.9
    for _ in range(100):
        mid = math.sqrt(lo * hi)
        if number_density(mid, dmin, dmax) < lam:
            lo = mid
        else:
            hi = mid
    return math.sqrt(lo * hi)


def sample_diameters(rng: np.random.Generator, n: int, q: float, dmin: float, dmax: float) -> np.ndarray:
    """n diameters from the pdf ~ exp(-q D) / D^2 on [dmin, dmax] (tabulated inverse CDF)."""
    D = np.geomspace(dmin, dmax, 4096)
    pdf = np.exp(-q * D) / D ** 2
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (pdf[1:] + pdf[:-1]) * np.diff(D))])
    cdf /= cdf[-1]
    return np.interp(rng.uniform(0, 1, n), cdf, D)


class _Grid:
    """Spatial hash of placed discs for overlap tests."""

    def __init__(self, cell: float):
        self.cell = cell
        self.cells: Dict[Tuple[int, int], List[Tuple[float, float, float]]] = {}
        self.rmax = 0.0

    def free(self, x: float, y: float, r: float, gap: float) -> bool:
        reach = r + self.rmax + gap
        c = self.cell
        i0, i1 = int(math.floor((x - reach) / c)), int(math.floor((x + reach) / c))
        j0, j1 = int(math.floor((y - reach) / c)), int(math.floor((y + reach) / c))
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                for (px, py, pr) in self.cells.get((i, j), ()):
                    if (px - x) ** 2 + (py - y) ** 2 < (pr + r + gap) ** 2:
                        return False
        return True

    def add(self, x: float, y: float, r: float) -> None:
        self.cells.setdefault((int(math.floor(x / self.cell)), int(math.floor(y / self.cell))), []).append((x, y, r))
        self.rmax = max(self.rmax, r)


def _path_distance(path_pts: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    out = np.full(x.shape, np.inf)
    for i0 in range(0, len(path_pts), 256):
        p = path_pts[i0:i0 + 256]
        d = np.hypot(x[:, None] - p[None, :, 0], y[:, None] - p[None, :, 1]).min(axis=1)
        out = np.minimum(out, d)
    return out


def _place(rng: np.random.Generator, diam: np.ndarray, grid: _Grid, region, path_pts: Optional[np.ndarray],
           clearance: float, gap: float, max_tries: int = 60) -> np.ndarray:
    """Place discs (big first) uniformly in region without overlap; returns (N, 2), NaN when no room."""
    xy = np.full((len(diam), 2), np.nan)
    x0, x1, y0, y1, inside = region
    order = np.argsort(-diam, kind="stable")
    batch = 16
    for idx in order:
        r = diam[idx] / 2
        placed = False
        for _ in range(max_tries // batch + 1):
            cx = rng.uniform(x0, x1, batch)
            cy = rng.uniform(y0, y1, batch)
            ok = inside(cx, cy)
            if path_pts is not None and clearance > 0:
                ok &= _path_distance(path_pts, cx, cy) > clearance + r
            for k in np.nonzero(ok)[0]:
                if grid.free(cx[k], cy[k], r, gap):
                    grid.add(cx[k], cy[k], r)
                    xy[idx] = (cx[k], cy[k])
                    placed = True
                    break
            if placed:
                break
    return xy


def populations(spec: Dict[str, Any], terrain, path: np.ndarray) -> Dict[str, Any]:
    """Draw and place boulders, main rocks and gravel; returns a dict of arrays.

    Keys: x, y, z (terrain under centre), diameter, height, yaw, elongation,
    height_ratio, proto, kind (0 gravel, 1 main, 2 boulder), tint; plus the
    population statistics (k, lambda, counts).
    """
    r = spec["rocks"]
    seed = spec["seed"]
    hx, hy = terrain.half_x, terrain.half_y
    area = 4 * hx * hy
    path_pts = path[::25]
    stats: Dict[str, Any] = {}

    d = r["mean_distance_m"]
    lam = 1.0 / (4.0 * d ** 2) if r["distance_meaning"] == "nearest_neighbour" else 1.0 / d ** 2
    k = abundance_for_density(lam, r["diameter_min_m"], r["diameter_max_m"])
    q = golombek_q(k)
    stats.update({"main_density_per_m2": lam, "rock_abundance_k": k, "golombek_q": q})

    rng_b = stream(seed, "boulders")
    nb = int(rng_b.poisson(r["boulders"]["count_per_ha"] * area / 1e4))
    db = sample_diameters(rng_b, nb, q, r["boulders"]["diameter_min_m"], r["boulders"]["diameter_max_m"])
    rng_m = stream(seed, "rocks")
    nm = int(round(lam * area))
    if r["size_law"] == "uniform":
        dm = rng_m.uniform(r["diameter_min_m"], r["diameter_max_m"], nm)
    else:
        dm = sample_diameters(rng_m, nm, q, r["diameter_min_m"], r["diameter_max_m"])
    rng_g = stream(seed, "gravel")
    corridor = spec["terrain"]["mesh"]["mid_radius_m"]
    # gravel region: bounding box of the corridor, filtered by distance
    gx0, gy0 = np.maximum(path.min(axis=0) - corridor, [-hx, -hy])
    gx1, gy1 = np.minimum(path.max(axis=0) + corridor, [hx, hy])
    sample = rng_g.uniform(0, 1, (4000, 2)) * [gx1 - gx0, gy1 - gy0] + [gx0, gy0]
    frac = float(np.mean(_path_distance(path_pts, sample[:, 0], sample[:, 1]) < corridor))
    g_area = frac * (gx1 - gx0) * (gy1 - gy0)
    ng = int(rng_g.poisson(r["gravel"]["count_per_m2"] * g_area))
    dg = sample_diameters(rng_g, ng, q, r["gravel"]["diameter_min_m"], r["gravel"]["diameter_max_m"])

    grid = _Grid(1.0)
    full = (-hx, hx, -hy, hy, lambda x, y: np.ones(x.shape, dtype=bool))
    xyb = _place(rng_b, db, grid, full, path_pts, r["boulders"]["path_clearance_m"], 0.05)
    xym = _place(rng_m, dm, grid, full, path_pts, r["path_clearance_m"], 0.02)
    corr = (gx0, gx1, gy0, gy1, lambda x, y: _path_distance(path_pts, x, y) < corridor)
    xyg = _place(rng_g, dg, grid, corr, None, 0.0, 0.005, max_tries=32)

    diam = np.concatenate([db, dm, dg])
    xy = np.vstack([xyb, xym, xyg]) if len(diam) else np.zeros((0, 2))
    kind = np.concatenate([np.full(nb, 2), np.full(nm, 1), np.full(ng, 0)]).astype(np.int32)
    ok = np.isfinite(xy[:, 0])
    stats.update({"boulders": int(np.sum(ok & (kind == 2))), "main": int(np.sum(ok & (kind == 1))),
                  "gravel": int(np.sum(ok & (kind == 0))), "main_requested": nm,
                  "gravel_area_m2": g_area})
    diam, xy, kind = diam[ok], xy[ok], kind[ok]
    n = len(diam)
    rng_s = stream(seed, "rock-shapes")
    yaw = rng_s.uniform(0, 2 * np.pi, n)
    elong = rng_s.uniform(1.0, r["elongation_max"], n)
    hr = rng_s.uniform(r["height_ratio_min"], r["height_ratio_max"], n)
    # main rocks and boulders draw from rocks.prototypes shapes, gravel from GRAVEL_PROTOTYPES
    nproto = np.where(kind == 0, GRAVEL_PROTOTYPES, r["prototypes"])
    proto = np.floor(rng_s.uniform(0, 1, n) * nproto).astype(np.int32)
    tint = np.clip(1.0 + r["color_variation"] * rng_s.uniform(-1, 1, n), 0.05, 3.0)
    z = terrain.height(xy[:, 0], xy[:, 1])
    return {"x": xy[:, 0], "y": xy[:, 1], "z": z, "diameter": diam, "height": hr * diam, "yaw": yaw,
            "elongation": elong, "height_ratio": hr, "proto": proto, "kind": kind, "tint": tint, "stats": stats}


# -- shapes ----------------------------------------------------------------

def icosphere(level: int) -> Tuple[np.ndarray, np.ndarray]:
    t = (1 + 5 ** 0.5) / 2
    v = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t],
                  [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], dtype=np.float64)
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
                  [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5],
                  [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]], dtype=np.int64)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    for _ in range(level):
        e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        uniq, inv = np.unique(e, axis=0, return_inverse=True)
        mid = v[uniq[:, 0]] + v[uniq[:, 1]]
        mid /= np.linalg.norm(mid, axis=1, keepdims=True)
        nf = len(f)
        m = inv.reshape(3, nf).T + len(v)  # midpoints of edges 01, 12, 20
        v = np.vstack([v, mid])
        a, b, c = f[:, 0], f[:, 1], f[:, 2]
        m01, m12, m20 = m[:, 0], m[:, 1], m[:, 2]
        f = np.concatenate([np.stack([a, m01, m20], 1), np.stack([b, m12, m01], 1),
                            np.stack([c, m20, m12], 1), np.stack([m01, m12, m20], 1)])
    return v, f


def rock_shape(rng: np.random.Generator, level: int) -> Tuple[np.ndarray, np.ndarray]:
    """One irregular rock: an icosphere with low-frequency radial waves and random planar cuts.

    Normalised so that its largest horizontal extent (diameter) is 1, its
    bounding-box centre is on the z axis, and z spans [0, 1].
    """
    v, f = icosphere(level)
    r = np.ones(len(v))
    for _ in range(6):
        kvec = rng.normal(size=3)
        kvec *= rng.uniform(1.5, 4.0) / np.linalg.norm(kvec)
        r += rng.uniform(0.03, 0.09) * np.cos(v @ kvec + rng.uniform(0, 2 * np.pi))
    v = v * r[:, None]
    for _ in range(int(rng.integers(6, 14))):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        o = rng.uniform(0.55, 0.95)
        d = v @ n
        m = d > o
        v[m] -= (d[m] - o)[:, None] * n
    # flatter base: squash the lower half
    v[:, 2] = np.where(v[:, 2] < 0, v[:, 2] * 0.6, v[:, 2])
    lo, hi = v.min(axis=0), v.max(axis=0)
    v[:, :2] -= (lo[:2] + hi[:2]) / 2
    v[:, 2] = (v[:, 2] - lo[2]) / (hi[2] - lo[2])
    v[:, :2] /= horizontal_diameter(v[:, :2])
    # planar cuts can collapse triangles: drop those without a well-defined normal
    a = np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    f = f[a > 1e-6 * np.median(a)]
    return v, f


def _outline(xy: np.ndarray, bins: int = 128) -> np.ndarray:
    """The outermost point in each of `bins` directions (a superset of the convex hull's extreme points)."""
    ang = np.arctan2(xy[:, 1], xy[:, 0])
    rad = np.hypot(xy[:, 0], xy[:, 1])
    b = ((ang + np.pi) / (2 * np.pi) * bins).astype(int) % bins
    order = np.lexsort((-rad, b))
    first = np.ones(len(order), dtype=bool)
    first[1:] = b[order][1:] != b[order][:-1]
    return xy[order[first]]


def horizontal_diameter(xy: np.ndarray) -> float:
    """Largest distance between two points (the largest horizontal extent of a rock)."""
    p = _outline(xy) if len(xy) > 256 else xy
    d = p[:, None, :] - p[None, :, :]
    return float(np.sqrt((d ** 2).sum(-1).max()))


def prototypes(spec: Dict[str, Any], n: int, level: int, name: str) -> List[Tuple[np.ndarray, np.ndarray]]:
    rng = stream(spec["seed"], name)
    return [rock_shape(rng, level) for _ in range(n)]


def instance_transforms(pop: Dict[str, Any], protos: List[Tuple[np.ndarray, np.ndarray]], burial: float):
    """Per-rock scale (sx, sy, sz) and origin z so that the diameter and height in the catalogue are exact.

    With elongation e the prototype is scaled by (a, a/e, c): a is chosen so the
    largest horizontal extent is the rock's diameter; c makes the full height
    height / (1 - burial), and the origin sits burial * full height below the
    terrain under the centre.
    """
    n = len(pop["diameter"])
    if n and int(pop["proto"].max()) >= len(protos):
        raise ValueError("rock prototype index %d out of range (%d shapes)" % (int(pop["proto"].max()), len(protos)))
    sx = np.full(n, np.nan)
    hulls = []
    for v, _ in protos:
        xy = v[:, :2]
        # hull-ish subset: points with the largest radius in 64 directions
        ang = np.arctan2(xy[:, 1], xy[:, 0])
        rad = np.hypot(xy[:, 0], xy[:, 1])
        bins = ((ang + np.pi) / (2 * np.pi) * 64).astype(int) % 64
        keep = []
        for b in range(64):
            m = np.nonzero(bins == b)[0]
            if len(m):
                keep.append(m[np.argmax(rad[m])])
        hulls.append(xy[keep])
    emax = max(1.0, float(pop["elongation"].max())) if n else 1.0
    etab = np.linspace(1.0, emax, 33)
    for p in range(len(protos)):
        sel = np.nonzero(pop["proto"] == p)[0]
        if len(sel) == 0:
            continue
        h = hulls[p]
        pts = h[None, :, :] * np.stack([np.ones_like(etab), 1 / etab], 1)[:, None, :]
        d = pts[:, :, None, :] - pts[:, None, :, :]
        diam_tab = np.sqrt((d ** 2).sum(-1).max(axis=(1, 2)))
        # piecewise-linear in e: exact at the table nodes, < 0.1 % off between them
        sx[sel] = pop["diameter"][sel] / np.interp(pop["elongation"][sel], etab, diam_tab)
    sy = sx / pop["elongation"]
    full = pop["height"] / (1 - burial)
    sz = full
    z0 = pop["z"] - burial * full
    return np.stack([sx, sy, sz], 1), z0

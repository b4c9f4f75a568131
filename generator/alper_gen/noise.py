"""Seeded, non-periodic 2-D gradient noise and fractal sums (numpy only).

Lattice gradients come from an integer hash of (ix, iy, seed), so the noise
never repeats (no permutation table, no period). Each octave is rotated and
offset by its own random amount, which hides the lattice axes.
"""
from __future__ import annotations

import numpy as np

_M1 = np.uint64(0x9E3779B97F4A7C15)
_M2 = np.uint64(0xBF58476D1CE4E5B9)
_M3 = np.uint64(0x94D049BB133111EB)


_NDIR = 256
_ANG = (np.arange(_NDIR) + 0.5) * (2 * np.pi / _NDIR)
_GX = np.cos(_ANG)
_GY = np.sin(_ANG)


def _hash(ix: np.ndarray, iy: np.ndarray, seed: int) -> np.ndarray:
    """splitmix64-style hash of two int64 lattice coordinates and a seed."""
    with np.errstate(over="ignore"):
        h = (ix.astype(np.uint64) * _M1) ^ (iy.astype(np.uint64) * _M3) ^ np.uint64(seed & 0xFFFFFFFFFFFF) * _M2
        h ^= h >> np.uint64(30)
        h *= _M2
        h ^= h >> np.uint64(27)
        h *= _M3
        h ^= h >> np.uint64(31)
    return h


def gradient_noise(u: np.ndarray, v: np.ndarray, seed: int) -> np.ndarray:
    """Perlin-style gradient noise at lattice coordinates (u, v); values in about [-0.7, 0.7]."""
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    iu = np.floor(u)
    iv = np.floor(v)
    fu = u - iu
    fv = v - iv
    iu = iu.astype(np.int64)
    iv = iv.astype(np.int64)

    def grad(dx: int, dy: int) -> np.ndarray:
        k = (_hash(iu + dx, iv + dy, seed) >> np.uint64(40)).astype(np.intp) & (_NDIR - 1)
        return _GX[k] * (fu - dx) + _GY[k] * (fv - dy)

    n00 = grad(0, 0)
    n10 = grad(1, 0)
    n01 = grad(0, 1)
    n11 = grad(1, 1)
    su = fu * fu * fu * (fu * (fu * 6 - 15) + 10)
    sv = fv * fv * fv * (fv * (fv * 6 - 15) + 10)
    a = n00 + su * (n10 - n00)
    b = n01 + su * (n11 - n01)
    return a + sv * (b - a)


class Fbm:
    """Sum of octaves of gradient noise, each octave rotated and offset."""

    def __init__(self, rng: np.random.Generator, wavelength_m: float, octaves: int,
                 persistence: float = 0.5, lacunarity: float = 2.0):
        self.octaves = []
        amp = 1.0
        lam = wavelength_m
        for _ in range(octaves):
            ang = rng.uniform(0, 2 * np.pi)
            off = rng.uniform(-1e4, 1e4, size=2)
            seed = int(rng.integers(0, 2**47))
            self.octaves.append((lam, amp, np.cos(ang), np.sin(ang), off, seed))
            amp *= persistence
            lam /= lacunarity
        self.norm = 1.0

    def raw(self, x: np.ndarray, y: np.ndarray, min_wavelength: float = 0.0) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        out = np.zeros(np.broadcast(x, y).shape)
        for lam, amp, c, s, off, seed in self.octaves:
            if lam < min_wavelength:
                continue
            u = (c * x - s * y) / lam + off[0]
            v = (s * x + c * y) / lam + off[1]
            out += amp * gradient_noise(u, v, seed)
        return out

    def normalise_rms(self, half_x: float, half_y: float, n: int = 256) -> None:
        """Scale so that the r.m.s. over the terrain (an n x n sample grid) is 1."""
        xs = np.linspace(-half_x, half_x, n)
        ys = np.linspace(-half_y, half_y, n)
        X, Y = np.meshgrid(xs, ys)
        r = self.raw(X, Y)
        rms = float(np.sqrt(np.mean((r - r.mean()) ** 2)))
        self.mean = float(r.mean())
        self.norm = 1.0 / rms if rms > 0 else 1.0

    def __call__(self, x: np.ndarray, y: np.ndarray, min_wavelength: float = 0.0) -> np.ndarray:
        """Normalised noise; octaves shorter than min_wavelength are left out (band limit)."""
        return (self.raw(x, y, min_wavelength) - getattr(self, "mean", 0.0)) * self.norm

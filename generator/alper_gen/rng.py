"""Independent, named random streams derived from the scene seed.

Every component draws from its own stream, so that e.g. changing the
trajectory never changes the rocks, and rendering a frame subset never
changes anything else.
"""
from __future__ import annotations

import zlib

import numpy as np


def stream(seed: int, name: str, *extra: int) -> np.random.Generator:
    key = [int(seed), zlib.crc32(name.encode("utf-8"))] + [int(e) for e in extra]
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(key)))

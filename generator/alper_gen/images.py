"""PNG writer/reader (8/16-bit, pure Python + zlib) and heightmap loading.

The writer is deterministic: no time stamps, no text chunks, filter type
"Up" on every row, zlib level 6. The reader handles non-interlaced grey,
grey+alpha, RGB and RGBA at 8 or 16 bits with all five filter types.
"""
from __future__ import annotations

import functools
import os
import struct
import zlib

import numpy as np

_SIG = b"\x89PNG\r\n\x1a\n"


def _chunk(tag: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)


def write_png(path: str, img: np.ndarray) -> None:
    """Write an H x W uint8 or uint16 array as a grey PNG (row 0 = top)."""
    img = np.asarray(img)
    if img.ndim != 2:
        raise ValueError("write_png: expected a 2-D grey image, got shape %s" % (img.shape,))
    if img.dtype == np.uint8:
        depth = 8
        raw = img
    elif img.dtype == np.uint16:
        depth = 16
        raw = img.astype(">u2")
    else:
        raise ValueError("write_png: dtype must be uint8 or uint16, got %s" % img.dtype)
    h, w = img.shape
    rows = raw.view(np.uint8).reshape(h, -1)
    up = np.empty_like(rows)
    up[0] = rows[0]
    up[1:] = rows[1:] - rows[:-1]  # uint8 wrap-around = PNG "Up" filter
    filt = np.empty((h, rows.shape[1] + 1), dtype=np.uint8)
    filt[:, 0] = 2
    filt[0, 0] = 0
    filt[0, 1:] = rows[0]
    filt[1:, 1:] = up[1:]
    ihdr = struct.pack(">IIBBBBB", w, h, depth, 0, 0, 0, 0)
    data = _SIG + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", zlib.compress(filt.tobytes(), 6)) + _chunk(b"IEND", b"")
    with open(path, "wb") as f:
        f.write(data)


def _paeth_row(line: np.ndarray, prev: np.ndarray, bpp: int) -> np.ndarray:
    out = line.astype(np.int32)
    pr = prev.astype(np.int32)
    for i in range(len(out)):
        a = out[i - bpp] if i >= bpp else 0
        b = pr[i]
        c = pr[i - bpp] if i >= bpp else 0
        p = a + b - c
        pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
        pred = a if (pa <= pb and pa <= pc) else (b if pb <= pc else c)
        out[i] = (out[i] + pred) & 0xFF
    return out.astype(np.uint8)


def read_png(path: str) -> np.ndarray:
    """Read a PNG; returns H x W (grey) or H x W x C array of uint8 / uint16."""
    with open(path, "rb") as f:
        buf = f.read()
    if buf[:8] != _SIG:
        raise ValueError("%s: not a PNG file" % path)
    pos = 8
    idat = []
    ihdr = None
    while pos < len(buf):
        (n,) = struct.unpack_from(">I", buf, pos)
        tag = buf[pos + 4:pos + 8]
        data = buf[pos + 8:pos + 8 + n]
        pos += 12 + n
        if tag == b"IHDR":
            ihdr = struct.unpack(">IIBBBBB", data)
        elif tag == b"IDAT":
            idat.append(data)
        elif tag == b"IEND":
            break
    if ihdr is None or len(ihdr) != 7:
        raise ValueError("%s: no IHDR chunk" % path)
    w, h, depth, ctype, _, _, interlace = ihdr
    if w == 0 or h == 0 or w * h > 400_000_000:
        raise ValueError("%s: image of %d x %d pixels; expected 1 to 4e8 pixels" % (path, w, h))
    if interlace:
        raise ValueError("%s: interlaced PNG not supported" % path)
    if ctype not in (0, 2, 4, 6) or depth not in (8, 16):
        raise ValueError("%s: only 8/16-bit grey/RGB(A) PNG supported" % path)
    chans = {0: 1, 2: 3, 4: 2, 6: 4}[ctype]
    bpp = chans * depth // 8
    stride = w * bpp
    data = zlib.decompress(b"".join(idat))
    if len(data) != h * (stride + 1):
        raise ValueError("%s: image data of %d bytes; expected %d for %d x %d pixels" % (path, len(data), h * (stride + 1), w, h))
    raw = np.frombuffer(data, dtype=np.uint8).reshape(h, stride + 1)
    out = np.zeros((h, stride), dtype=np.uint8)
    prev = np.zeros(stride, dtype=np.uint8)
    for r in range(h):
        ft = raw[r, 0]
        line = raw[r, 1:]
        if ft == 0:
            cur = line.copy()
        elif ft == 1:
            cur = line.copy()
            for k in range(bpp):
                cur[k::bpp] = np.cumsum(line[k::bpp].astype(np.int64)) & 0xFF
        elif ft == 2:
            cur = ((line.astype(np.int32) + prev) & 0xFF).astype(np.uint8)
        elif ft == 3:
            cur = line.astype(np.int32)
            p = prev.astype(np.int32)
            for i in range(stride):
                a = cur[i - bpp] if i >= bpp else 0
                cur[i] = (cur[i] + ((a + p[i]) >> 1)) & 0xFF
            cur = cur.astype(np.uint8)
        elif ft == 4:
            cur = _paeth_row(line, prev, bpp)
        else:
            raise ValueError("%s: bad PNG filter %d" % (path, ft))
        out[r] = cur
        prev = cur
    if depth == 16:
        arr = out.view(">u2").astype(np.uint16).reshape(h, w, chans)
    else:
        arr = out.reshape(h, w, chans)
    return arr[:, :, 0] if chans == 1 else arr


def read_heightmap(path: str) -> np.ndarray:
    """A heightmap as float64 in [0, 1] (PNG) or raw values (EXR), row 0 = north,
    read-only.

    Raises ValueError naming the file and what was expected when the file is not
    a readable 8/16-bit PNG or scanline EXR, has fewer than 2 x 2 pixels or holds
    a non-finite height. Decoded once per process and file version: the spec's
    validation and the terrain read the same file."""
    try:
        st = os.stat(path)
    except OSError as e:
        raise ValueError("%s: cannot read (%s)" % (path, e.strerror))
    return _decode_heightmap(path, st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=4)
def _decode_heightmap(path: str, _mtime_ns: int, _size: int) -> np.ndarray:
    expected = "an 8/16-bit grey or RGB PNG or a scanline EXR with channel Y, R, V or Z"
    try:
        if path.lower().endswith(".exr"):
            from .exr import read_exr
            ch = read_exr(path)
            if not ch:
                raise ValueError("no channel")
            name = next((n for n in ("Y", "R", "V", "Z") if n in ch), sorted(ch)[0])
            a = ch[name].astype(np.float64)
        else:
            a = read_png(path)
            scale = 65535.0 if a.dtype == np.uint16 else 255.0
            if a.ndim == 3:
                a = a[:, :, 0]
            a = a.astype(np.float64) / scale
    except OSError as e:
        raise ValueError("%s: cannot read (%s)" % (path, e.strerror))
    except (ValueError, KeyError, IndexError, struct.error, zlib.error, UnicodeDecodeError, TypeError) as e:
        reason = str(e)
        if reason.startswith(path + ": "):
            reason = reason[len(path) + 2:]
        raise ValueError("%s: not a readable heightmap (%s: %s); expected %s"
                         % (path, type(e).__name__, reason, expected))
    if a.ndim != 2 or a.shape[0] < 2 or a.shape[1] < 2:
        raise ValueError("%s: heightmap of %s pixels; expected at least 2 x 2" % (path, " x ".join(map(str, a.shape))))
    if not np.all(np.isfinite(a)):
        r, c = np.argwhere(~np.isfinite(a))[0]
        raise ValueError("%s: height %r at row %d column %d; expected finite heights" % (path, a[r, c], r, c))
    a.setflags(write=False)
    return a

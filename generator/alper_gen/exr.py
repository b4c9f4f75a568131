"""Minimal scanline OpenEXR reader and writer (pure Python + numpy).

Writer: one or more FLOAT (32-bit) channels, NO_COMPRESSION or ZIP (zlib),
increasing-Y scanlines, exactly what docs/dataset-format.md asks for
(channel ``Y``). Output is byte-identical for identical input.

Reader: scanline files with NONE, ZIPS or ZIP compression and HALF / FLOAT /
UINT channels -- enough for our own files and for Blender's render output
(written with ``exr_codec = 'NONE'`` or ``'ZIP'``).
"""
from __future__ import annotations

import struct
import zlib
from typing import Dict, Tuple

import numpy as np

MAGIC = 20000630
_PIXEL_TYPES = {0: np.dtype("<u4"), 1: np.dtype("<f2"), 2: np.dtype("<f4")}
_COMPRESSION_LINES = {0: 1, 2: 1, 3: 16}  # NONE, ZIPS, ZIP
NO_COMPRESSION = 0
ZIP_COMPRESSION = 3


def _attr(name: str, typ: str, data: bytes) -> bytes:
    return name.encode() + b"\0" + typ.encode() + b"\0" + struct.pack("<i", len(data)) + data


def _zip_predict_encode(raw: bytes) -> bytes:
    a = np.frombuffer(raw, dtype=np.uint8)
    # interleave: even bytes first, then odd bytes
    inter = np.concatenate([a[0::2], a[1::2]])
    d = inter.astype(np.int16)
    out = np.empty_like(d)
    out[0] = d[0]
    out[1:] = (d[1:] - d[:-1] + 128 + 256) % 256
    return zlib.compress(out.astype(np.uint8).tobytes(), 6)


def _zip_predict_decode(comp: bytes, expected: int) -> bytes:
    raw = zlib.decompress(comp)
    if len(raw) != expected:
        raise ValueError("EXR: ZIP block has %d bytes, expected %d" % (len(raw), expected))
    d = np.frombuffer(raw, dtype=np.uint8).astype(np.int64)
    d[1:] -= 128
    t = np.cumsum(d) % 256
    t = t.astype(np.uint8)
    half = (len(t) + 1) // 2
    out = np.empty_like(t)
    out[0::2] = t[:half]
    out[1::2] = t[half:]
    return out.tobytes()


def write_exr(path: str, channels: Dict[str, np.ndarray], compression: int = ZIP_COMPRESSION) -> None:
    """Write float32 channels (all H x W, row 0 = top) to a scanline EXR."""
    names = sorted(channels)
    if not names:
        raise ValueError("write_exr: no channel")
    arrs = [np.ascontiguousarray(channels[n], dtype="<f4") for n in names]
    h, w = arrs[0].shape
    for n, a in zip(names, arrs):
        if a.shape != (h, w):
            raise ValueError("write_exr: channel %s has shape %s, expected %s" % (n, a.shape, (h, w)))
    if compression not in (NO_COMPRESSION, ZIP_COMPRESSION):
        raise ValueError("write_exr: compression must be NONE (0) or ZIP (3)")
    chlist = b"".join(n.encode() + b"\0" + struct.pack("<iBBBBii", 2, 0, 0, 0, 0, 1, 1) for n in names) + b"\0"
    box = struct.pack("<iiii", 0, 0, w - 1, h - 1)
    header = struct.pack("<ii", MAGIC, 2)
    header += _attr("channels", "chlist", chlist)
    header += _attr("compression", "compression", bytes([compression]))
    header += _attr("dataWindow", "box2i", box)
    header += _attr("displayWindow", "box2i", box)
    header += _attr("lineOrder", "lineOrder", b"\0")
    header += _attr("pixelAspectRatio", "float", struct.pack("<f", 1.0))
    header += _attr("screenWindowCenter", "v2f", struct.pack("<ff", 0.0, 0.0))
    header += _attr("screenWindowWidth", "float", struct.pack("<f", 1.0))
    header += b"\0"
    lines = _COMPRESSION_LINES[compression]
    nblocks = (h + lines - 1) // lines
    blocks = []
    for b in range(nblocks):
        y0 = b * lines
        y1 = min(h, y0 + lines)
        raw = b"".join(b"".join(a[y].tobytes() for a in arrs) for y in range(y0, y1))
        if compression == ZIP_COMPRESSION:
            comp = _zip_predict_encode(raw)
            data = comp if len(comp) < len(raw) else raw
        else:
            data = raw
        blocks.append(struct.pack("<ii", y0, len(data)) + data)
    offset = len(header) + 8 * nblocks
    table = []
    for blk in blocks:
        table.append(struct.pack("<Q", offset))
        offset += len(blk)
    with open(path, "wb") as f:
        f.write(header)
        f.write(b"".join(table))
        f.write(b"".join(blocks))


def _parse_header(buf: bytes) -> Tuple[dict, int]:
    magic, version = struct.unpack_from("<ii", buf, 0)
    if magic != MAGIC:
        raise ValueError("not an OpenEXR file")
    if version & 0x200:
        raise ValueError("EXR: tiled files are not supported")
    if version & 0x1000:
        raise ValueError("EXR: multi-part files are not supported")
    pos = 8
    attrs = {}
    while True:
        end = buf.index(b"\0", pos)
        name = buf[pos:end].decode()
        pos = end + 1
        if not name:
            break
        end = buf.index(b"\0", pos)
        typ = buf[pos:end].decode()
        pos = end + 1
        (size,) = struct.unpack_from("<i", buf, pos)
        pos += 4
        attrs[name] = (typ, buf[pos:pos + size])
        pos += size
    return attrs, pos


def read_exr(path: str) -> Dict[str, np.ndarray]:
    """Read every channel of a scanline EXR as float32 arrays (row 0 = top)."""
    with open(path, "rb") as f:
        buf = f.read()
    attrs, pos = _parse_header(buf)
    for req in ("channels", "compression", "dataWindow"):
        if req not in attrs:
            raise ValueError("EXR: no %r attribute in the header" % req)
    chl = attrs["channels"][1]
    chans = []
    p = 0
    while chl[p:p + 1] != b"\0":
        end = chl.index(b"\0", p)
        name = chl[p:end].decode()
        ptype, _, _, _, _, xs, ys = struct.unpack_from("<iBBBBii", chl, end + 1)
        if xs != 1 or ys != 1:
            raise ValueError("EXR: sub-sampled channels are not supported")
        chans.append((name, _PIXEL_TYPES[ptype]))
        p = end + 1 + 16
    comp = attrs["compression"][1][0]
    if comp not in _COMPRESSION_LINES:
        raise ValueError("EXR: compression %d not supported (use NONE or ZIP)" % comp)
    xmin, ymin, xmax, ymax = struct.unpack("<iiii", attrs["dataWindow"][1])
    w, h = xmax - xmin + 1, ymax - ymin + 1
    lines = _COMPRESSION_LINES[comp]
    nblocks = (h + lines - 1) // lines
    offsets = struct.unpack_from("<%dQ" % nblocks, buf, pos)
    out = {n: np.empty((h, w), dtype=np.float32) for n, _ in chans}
    line_bytes = sum(dt.itemsize for _, dt in chans) * w
    for off in offsets:
        y, size = struct.unpack_from("<ii", buf, off)
        data = buf[off + 8: off + 8 + size]
        row0 = y - ymin
        nl = min(lines, h - row0)
        if comp != 0 and size < line_bytes * nl:
            data = _zip_predict_decode(data, line_bytes * nl)
        q = 0
        for r in range(row0, row0 + nl):
            for n, dt in chans:
                nb = dt.itemsize * w
                out[n][r] = np.frombuffer(data, dtype=dt, count=w, offset=q).astype(np.float32)
                q += nb
    return out


def read_exr_channel(path: str, name: str = "Y") -> np.ndarray:
    chans = read_exr(path)
    if name not in chans:
        raise ValueError("%s: no channel %r (has %s)" % (path, name, sorted(chans)))
    return chans[name]

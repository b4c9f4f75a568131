"""Scanline OpenEXR reading in numpy + zlib.

Covers what the dataset writers produce (one FLOAT channel, ZIP) and more:
HALF, FLOAT and UINT channels; NONE, RLE, ZIPS and ZIP compression. Tiled,
multi-part, deep and sub-sampled files, and the lossy or wavelet codecs
(PIZ, PXR24, B44, DWA), are refused with an error naming the file.
"""
import struct
import zlib

import numpy as np

from .errors import Error, read_bytes

MAGIC = 20000630
# The C++ reader's bounds (core/exr_io.h), checked before any allocation.
MAX_SIDE_PX = 100000
MAX_PIXELS = 400000000

_PIXEL_TYPES = {0: np.dtype("<u4"), 1: np.dtype("<f2"), 2: np.dtype("<f4")}
_COMPRESSION = {0: ("NONE", 1), 1: ("RLE", 1), 2: ("ZIPS", 1), 3: ("ZIP", 16),
                4: ("PIZ", 32), 5: ("PXR24", 16), 6: ("B44", 32), 7: ("B44A", 32),
                8: ("DWAA", 32), 9: ("DWAB", 256)}
_SUPPORTED = (0, 1, 2, 3)


def _undo_predictor(raw):
    # OpenEXR's ZIP and RLE both store byte deltas (+128) of the bytes
    # reordered as all even-indexed bytes, then all odd-indexed ones.
    d = np.frombuffer(raw, dtype=np.uint8)
    t = np.cumsum(d.astype(np.int64) - np.r_[0, np.full(len(d) - 1, 128)]).astype(np.uint8) \
        if len(d) else d
    out = np.empty_like(t)
    half = (len(t) + 1) // 2
    out[0::2] = t[:half]
    out[1::2] = t[half:]
    return out.tobytes()


def _rle_decode(data, expected, where):
    out = bytearray()
    i = 0
    while i < len(data) and len(out) < expected:
        count = struct.unpack_from("<b", data, i)[0]
        i += 1
        if count < 0:
            out += data[i:i - count]
            i -= count
        else:
            if i >= len(data):
                break
            out += data[i:i + 1] * (count + 1)
            i += 1
    if len(out) != expected:
        raise Error("%s: RLE block decodes to %d bytes, expected %d" % (where, len(out), expected))
    return bytes(out)


def _parse_header(buf, path):
    if len(buf) < 8:
        raise Error("%s: not an OpenEXR file (%d bytes)" % (path, len(buf)))
    magic, version = struct.unpack_from("<ii", buf, 0)
    if magic != MAGIC:
        raise Error("%s: not an OpenEXR file (bad magic number)" % path)
    if version & 0x200:
        raise Error("%s: tiled OpenEXR, expected a scanline file" % path)
    if version & 0x1800:
        raise Error("%s: multi-part or deep OpenEXR, expected a single-part scanline file" % path)
    pos, attrs = 8, {}
    try:
        while True:
            end = buf.index(b"\0", pos)
            name = buf[pos:end].decode("latin-1")
            pos = end + 1
            if not name:
                return attrs, pos
            end = buf.index(b"\0", pos)
            typ = buf[pos:end].decode("latin-1")
            (size,) = struct.unpack_from("<i", buf, end + 1)
            pos = end + 5
            if size < 0 or pos + size > len(buf):
                raise ValueError("attribute '%s' runs past the end" % name)
            attrs[name] = (typ, buf[pos:pos + size])
            pos += size
    except (ValueError, struct.error) as e:
        raise Error("%s: not a readable EXR file (truncated or corrupt header: %s)" % (path, e)) from e


def _channels(attrs, path):
    chl = attrs["channels"][1]
    chans, p = [], 0
    try:
        while chl[p:p + 1] != b"\0":
            end = chl.index(b"\0", p)
            name = chl[p:end].decode("latin-1")
            ptype, _, _, _, _, xs, ys = struct.unpack_from("<iBBBBii", chl, end + 1)
            if ptype not in _PIXEL_TYPES:
                raise Error("%s: channel '%s' has pixel type %d, expected 0-2 (UINT, HALF, FLOAT)" %
                            (path, name, ptype))
            if xs != 1 or ys != 1:
                raise Error("%s: channel '%s' is sub-sampled (%d x %d), expected 1 x 1" % (path, name, xs, ys))
            chans.append((name, _PIXEL_TYPES[ptype]))
            p = end + 17
    except (ValueError, struct.error) as e:
        raise Error("%s: not a readable EXR file (corrupt channel list)" % path) from e
    return chans


def channel_names(path):
    attrs, _ = _parse_header(read_bytes(path), path)
    if "channels" not in attrs:
        raise Error("%s: not a readable EXR file (no 'channels' attribute)" % path)
    return [n for n, _ in _channels(attrs, path)]


def _pick(names, wanted, path):
    # core/exr_io.cpp PickChannel: the one channel, else Y, Z, R.
    if wanted:
        if wanted in names:
            return wanted
    elif len(names) == 1:
        return names[0]
    else:
        for n in ("Y", "Z", "R"):
            if n in names:
                return n
    raise Error("%s: no channel '%s' (channels: %s)" % (path, wanted or "Y", ", ".join(names) or "none"))


def read_exr(path, channel=""):
    """One channel of a scanline EXR as a float32 array (row 0 = top of the
    data window). With `channel` empty: the only channel, else Y, Z, R."""
    buf = read_bytes(path)
    attrs, pos = _parse_header(buf, path)
    for key in ("channels", "compression", "dataWindow"):
        if key not in attrs:
            raise Error("%s: not a readable EXR file (no '%s' attribute)" % (path, key))
    chans = _channels(attrs, path)
    name = _pick([n for n, _ in chans], channel, path)
    comp = attrs["compression"][1][0] if attrs["compression"][1] else -1
    if comp not in _SUPPORTED:
        raise Error("%s: EXR compression %s, expected NONE, RLE, ZIPS or ZIP" %
                    (path, _COMPRESSION.get(comp, (str(comp),))[0]))
    if len(attrs["dataWindow"][1]) != 16:
        raise Error("%s: not a readable EXR file (bad dataWindow)" % path)
    xmin, ymin, xmax, ymax = struct.unpack("<iiii", attrs["dataWindow"][1])
    w, h = xmax - xmin + 1, ymax - ymin + 1
    if w <= 0 or h <= 0:
        raise Error("%s: empty EXR data window" % path)
    if w > MAX_SIDE_PX or h > MAX_SIDE_PX or w * h > MAX_PIXELS:
        raise Error("%s: EXR data window %d x %d px, expected at most 100000 px a side and 4e8 pixels" %
                    (path, w, h))
    lines = _COMPRESSION[comp][1]
    nblocks = (h + lines - 1) // lines
    if pos + 8 * nblocks > len(buf):
        raise Error("%s: not a readable EXR file (truncated: the line offset table is cut)" % path)
    offsets = struct.unpack_from("<%dQ" % nblocks, buf, pos)
    line_bytes = sum(dt.itemsize for _, dt in chans) * w
    out = np.empty((h, w), dtype=np.float32)
    done = np.zeros(h, dtype=bool)
    for off in offsets:
        if off + 8 > len(buf):
            raise Error("%s: not a readable EXR file (truncated or corrupt: block at byte %d of %d)" %
                        (path, off, len(buf)))
        y, size = struct.unpack_from("<ii", buf, off)
        row0 = y - ymin
        if size < 0 or off + 8 + size > len(buf) or not 0 <= row0 < h or row0 % lines:
            raise Error("%s: not a readable EXR file (truncated or corrupt block of line %d)" % (path, y))
        n = min(lines, h - row0)
        expected = line_bytes * n
        data = buf[off + 8:off + 8 + size]
        where = "%s: line %d" % (path, y)
        if comp != 0 and size < expected:
            try:
                # Bounded: a corrupt block must not inflate without limit.
                data = _undo_predictor(zlib.decompressobj().decompress(data, expected + 1)
                                       if comp in (2, 3) else _rle_decode(data, expected, where))
            except zlib.error as e:
                raise Error("%s: not a readable EXR file (corrupt ZIP data: %s)" % (where, e)) from e
        if len(data) != expected:
            raise Error("%s: block holds %d bytes, expected %d" % (where, len(data), expected))
        q = 0
        for r in range(row0, row0 + n):
            for cname, dt in chans:
                if cname == name:
                    out[r] = np.frombuffer(data, dtype=dt, count=w, offset=q)
                q += dt.itemsize * w
        done[row0:row0 + n] = True
    if not done.all():
        raise Error("%s: not a readable EXR file (line %d has no block)" % (path, ymin + int(np.argmin(done))))
    return out

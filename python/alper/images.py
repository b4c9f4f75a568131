"""PNG reading through OpenCV, with the checks of core/image_io.cpp."""
import numpy as np

from .errors import Error, read_bytes

_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_IEND = b"IEND\xaeB`\x82"


def _cv2():
    try:
        import cv2
    except ImportError as e:
        raise Error("reading PNG images needs OpenCV's Python module cv2 "
                    "(Debian: apt-get install python3-opencv)") from e
    return cv2


def read_png(path, dtype):
    """A one-channel PNG of `dtype` (np.uint8 or np.uint16) as an H x W array."""
    data = read_bytes(path)
    if len(data) < 8 or data[:8] != _SIGNATURE:
        raise Error("%s: not a PNG file (bad signature)" % path)
    # libpng notices a cut file only with a warning after a partial decode.
    if len(data) < 8 + 25 + 12 or data[-8:] != _IEND:
        raise Error("%s: truncated PNG (no IEND chunk at the end)" % path)
    cv2 = _cv2()
    img = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    if img is None or img.size == 0:
        raise Error("%s: cannot decode PNG (corrupt data)" % path)
    want = np.dtype(dtype)
    if img.ndim != 2 or img.dtype != want:
        channels = 1 if img.ndim == 2 else img.shape[2]
        bits = {np.dtype(np.uint8): "8-bit", np.dtype(np.uint16): "16-bit"}.get(img.dtype, "other depth")
        raise Error("%s: expected %s grey PNG, got %d channel(s), %s" %
                    (path, "an 8-bit" if want == np.uint8 else "a 16-bit", channels, bits))
    return img

"""Errors of the reader: every message starts with the file it is about."""
import os


class Error(ValueError):
    """A dataset or campaign file is missing, unreadable or breaks the format."""


class MissingFileError(Error, FileNotFoundError):
    """A file the format requires is not there."""


def require_file(path):
    if not os.path.exists(path):
        raise MissingFileError("%s: file not found" % path)
    if not os.path.isfile(path):
        raise Error("%s: not a regular file" % path)


def read_bytes(path):
    require_file(path)
    try:
        with open(path, "rb") as f:
            return f.read()
    except OSError as e:
        raise Error("%s: cannot open: %s" % (path, e.strerror)) from e

"""CSV tables with the rules of core/csv.cpp: a header line, one cell per
column on every line, blank lines skipped, a cell quoted only when it starts
with '"' ("" inside for a quote), numbers decimal or nan/inf/-inf."""
import math
import re

from .errors import Error, read_bytes

_DECIMAL_CHARS = re.compile(r"[0-9+\-.eE]+\Z")
_INTEGER = re.compile(r"-?[0-9]+\Z")
_INT64 = (-(2 ** 63), 2 ** 63 - 1)


def _split(line, where):
    cells, cell, quoted, i = [], [], False, 0
    while i < len(line):
        c = line[i]
        if quoted:
            if c == '"' and line[i + 1:i + 2] == '"':
                cell.append('"')
                i += 1
            elif c == '"':
                quoted = False
            else:
                cell.append(c)
        elif c == '"' and not cell:
            quoted = True
        elif c == ",":
            cells.append("".join(cell))
            cell = []
        else:
            cell.append(c)
        i += 1
    if quoted:
        raise Error("%s: unterminated quoted cell" % where)
    cells.append("".join(cell))
    return cells


class CsvTable:
    """Rows of string cells; `line_of(r)` is the 1-based line of row r."""

    def __init__(self, source, header, rows, lines, dropped_last_line):
        self.source = source
        self.header = header
        self.rows = rows
        self.lines = lines
        self.dropped_last_line = dropped_last_line

    @classmethod
    def read(cls, path, drop_incomplete_last_line=False):
        """Reads `path`; with `drop_incomplete_last_line` a last data line
        without its newline (a write cut by a kill) is left out."""
        raw = read_bytes(path)
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as e:
            raise Error("%s: not UTF-8 text (byte %d)" % (path, e.start)) from e
        header, rows, lines, dropped = None, [], [], False
        pieces = text.split("\n")
        for n, line in enumerate(pieces, start=1):
            complete = n < len(pieces)
            if line.endswith("\r"):
                line = line[:-1]
            if not line:
                continue
            where = "%s:%d" % (path, n)
            if header is None:
                header = _split(line, where)
                continue
            if not complete and drop_incomplete_last_line:
                dropped = True
                break
            cells = _split(line, where)
            if len(cells) != len(header):
                raise Error("%s: %d cells, expected %d (one per column of the header)" %
                            (where, len(cells), len(header)))
            rows.append(cells)
            lines.append(n)
        if header is None:
            raise Error("%s: empty CSV file (no header line)" % path)
        return cls(path, header, rows, lines, dropped)

    def require_columns(self, names):
        """The header must start with `names`, in that order."""
        if self.header[:len(names)] != list(names):
            raise Error("%s:1: expected columns %s, got %s" %
                        (self.source, ",".join(names), ",".join(self.header)))

    def where(self, row):
        return "%s:%d" % (self.source, self.lines[row])

    def get_float(self, row, col):
        s = self.rows[row][col]
        v = None
        if s in ("nan", "inf", "-inf"):
            v = float(s)
        elif _DECIMAL_CHARS.match(s):
            try:
                v = float(s)
            except ValueError:
                pass
            # strtod's ERANGE: a finite-looking cell beyond the double range.
            if v is not None and math.isinf(v):
                v = None
        if v is None:
            raise Error("%s: column '%s': '%s' is not a number" % (self.where(row), self.header[col], s))
        return v

    def get_int(self, row, col):
        s = self.rows[row][col]
        if not _INTEGER.match(s) or not _INT64[0] <= int(s) <= _INT64[1]:
            raise Error("%s: column '%s': '%s' is not an integer" % (self.where(row), self.header[col], s))
        return int(s)

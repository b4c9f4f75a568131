"""JSON files and typed keys, with the checks and messages of core/json_io.h."""
import json

from .errors import Error, read_bytes


def _no_constant(name):
    # JSON has no NaN or Infinity; Python's parser would accept them.
    raise ValueError("%s is not valid JSON" % name)


def load_json(path):
    text = read_bytes(path)
    try:
        return json.loads(text.decode("utf-8"), parse_constant=_no_constant)
    except UnicodeDecodeError as e:
        raise Error("%s: invalid JSON: not UTF-8 text (byte %d)" % (path, e.start)) from e
    except json.JSONDecodeError as e:
        raise Error("%s: invalid JSON: %s at line %d, column %d" % (path, e.msg, e.lineno, e.colno)) from e
    except ValueError as e:
        raise Error("%s: invalid JSON: %s" % (path, e)) from e


_MISSING = object()


def find(obj, key_path, default=None):
    """The value at a dotted key path ("sun.elevation_deg"), or `default`."""
    cur = obj
    for part in key_path.split("."):
        if not isinstance(cur, dict) or part not in cur:
            return default
        cur = cur[part]
    return cur


_TYPES = {
    "bool": ("a boolean", lambda v: isinstance(v, bool)),
    "int": ("an integer", lambda v: isinstance(v, int) and not isinstance(v, bool)),
    "number": ("a number", lambda v: isinstance(v, (int, float)) and not isinstance(v, bool)),
    "string": ("a string", lambda v: isinstance(v, str)),
    "object": ("an object", lambda v: isinstance(v, dict)),
}

INT32 = (-(2 ** 31), 2 ** 31 - 1)
INT64 = (-(2 ** 63), 2 ** 63 - 1)


def _type_name(v):
    if v is None:
        return "null"
    return {bool: "boolean", int: "number", float: "number", str: "string",
            list: "array", dict: "object"}.get(type(v), type(v).__name__)


def get(obj, key_path, source, kind, default=_MISSING, int_range=INT32):
    """The value at `key_path` of `obj`, of `kind` ("bool", "int", "number",
    "string", "object"); `source` names the file in errors. Without `default`
    the key is required; a present key of another type is always an error."""
    v = find(obj, key_path, _MISSING)
    if v is _MISSING:
        if default is not _MISSING:
            return default
        raise Error("%s: missing key '%s'" % (source, key_path))
    what, ok = _TYPES[kind]
    if not ok(v):
        raise Error("%s: key '%s' must be %s, got %s (%s)" %
                    (source, key_path, what, _type_name(v), json.dumps(v)))
    if kind == "int" and not int_range[0] <= v <= int_range[1]:
        raise Error("%s: key '%s' = %d is out of range (%d to %d)" %
                    (source, key_path, v, int_range[0], int_range[1]))
    return float(v) if kind == "number" else v

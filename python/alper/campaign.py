"""Reading a campaign's results folder (docs/campaigns.md): runs.csv and
summary.json, as campaign/runner.cpp reads them."""
import math
import os
import warnings

import numpy as np

from . import jsonutil
from .csvutil import CsvTable
from .errors import Error

# Column -> kind, in file order: "int" and "float" cells are parsed, "bool"
# is an integer cell read as != 0, "str" is kept as written.
RUN_COLUMNS = (
    ("run_id", "int"), ("dataset", "str"), ("method", "str"), ("noise_id", "int"),
    ("initial_offset_m", "float"), ("initial_heading_deg", "float"), ("step_error_m", "float"),
    ("step_heading_deg", "float"), ("scale_error_pct", "float"), ("heading_drift_deg_per_m", "float"),
    ("feature_noise_px", "float"), ("orbital_noise_px", "float"), ("roll", "int"),
    ("first_frame", "int"), ("last_frame", "int"), ("segment_length_m", "float"),
    ("estimated", "bool"), ("estimate_frame", "int"), ("estimates", "int"),
    ("error_xy_m", "float"), ("error_yaw_deg", "float"), ("input_error_xy_m", "float"),
    ("input_error_yaw_deg", "float"), ("dr_distance_m", "float"), ("final_error_xy_m", "float"),
    ("final_dr_error_xy_m", "float"), ("runtime_ms", "float"), ("inliers", "int"),
    ("score", "float"), ("terrain", "str"), ("reason", "str"),
)
RUN_COLUMN_NAMES = tuple(n for n, _ in RUN_COLUMNS)
# A runs.csv written before the drift model has neither column; it reads as
# without drift (0).
DRIFT_COLUMNS = ("scale_error_pct", "heading_drift_deg_per_m")


def _number(s, where, column):
    # std::stod's grammar, which Python's float() shares but for '_' digit
    # separators and surrounding blanks.
    try:
        if "_" in s or s != s.strip():
            raise ValueError(s)
        return float(s)
    except ValueError:
        raise Error("%s: column '%s': '%s' is not a number" % (where, column, s)) from None


def _integer(s, where, column):
    v = _number(s, where, column)
    if not math.isfinite(v) or v != math.floor(v):
        raise Error("%s: column '%s': '%s' is not an integer" % (where, column, s))
    return int(v)


def read_runs(folder):
    """The rows of FOLDER/runs.csv as a list of dicts, one per run, keyed by
    RUN_COLUMN_NAMES: numbers parsed (int or float), `estimated` a bool,
    `dataset`, `method`, `terrain`, `reason` strings. A last line cut by a
    kill (no newline) is left out with a warning, as `alper campaign
    --resume` does."""
    path = os.path.join(os.fspath(folder), "runs.csv")
    t = CsvTable.read(path, drop_incomplete_last_line=True)
    columns = list(RUN_COLUMNS)
    legacy = DRIFT_COLUMNS[0] not in t.header
    if legacy:
        columns = [c for c in columns if c[0] not in DRIFT_COLUMNS]
    t.require_columns([n for n, _ in columns])
    runs = []
    for r, cells in enumerate(t.rows):
        where = t.where(r)
        run = {}
        for (name, kind), s in zip(columns, cells):
            if kind == "str":
                run[name] = s
            elif kind == "float":
                run[name] = _number(s, where, name)
            else:
                v = _integer(s, where, name)
                run[name] = v != 0 if kind == "bool" else v
        if legacy:
            for name in DRIFT_COLUMNS:
                run[name] = 0.0
        runs.append({n: run[n] for n in RUN_COLUMN_NAMES})
    if t.dropped_last_line:
        warnings.warn("%s: last line is cut (campaign running or killed); left out" % path)
    return runs


def runs_column(runs, name):
    """One column of read_runs() as a numpy array (float64, int64, bool or
    object for the text columns)."""
    kinds = dict(RUN_COLUMNS)
    if name not in kinds:
        raise KeyError("runs.csv has no column '%s' (columns: %s)" % (name, ", ".join(RUN_COLUMN_NAMES)))
    dtype = {"int": np.int64, "float": np.float64, "bool": bool, "str": object}[kinds[name]]
    return np.array([r[name] for r in runs], dtype=dtype)


def read_summary(folder):
    """FOLDER/summary.json as a dict: `runs`, `success_threshold_m` and
    `methods.<name>` with its figures, `per_noise`, `per_terrain`,
    `per_dataset`. A figure with no value (a NaN in the campaign) is None."""
    path = os.path.join(os.fspath(folder), "summary.json")
    s = jsonutil.load_json(path)
    if not isinstance(s, dict):
        raise Error("%s: expected a JSON object" % path)
    jsonutil.get(s, "runs", path, "int", int_range=jsonutil.INT64)
    jsonutil.get(s, "success_threshold_m", path, "number")
    methods = jsonutil.get(s, "methods", path, "object")
    for name, m in methods.items():
        where = "%s: methods.%s" % (path, name)
        if not isinstance(m, dict):
            raise Error("%s: expected an object" % where)
        jsonutil.get(m, "runs", where, "int", int_range=jsonutil.INT64)
        jsonutil.get(m, "estimates", where, "int", int_range=jsonutil.INT64)
    return s

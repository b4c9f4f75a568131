"""Scene specification: schema, defaults, validation (pure Python, no bpy).

The schema below is the single source of docs/scene-spec.md
(``python3 generator/cli.py spec-doc`` prints it; a test checks the doc is in
sync). Every key has a type, a unit, a default and an allowed range. An
unknown key, a wrong type or a value out of range raises ``SpecError`` whose
message names the key path and the allowed range.
"""
from __future__ import annotations

import copy
import json
import math
from typing import Any, Dict, List, Optional, Tuple


class SpecError(ValueError):
    """A scene spec that cannot be used; the message names key and range."""


class F:
    """One leaf of the schema."""

    def __init__(self, kind: str, default: Any, unit: str = "", lo: Any = None, hi: Any = None,
                 choices: Optional[List[str]] = None, doc: str = "", lo_open: bool = False,
                 hi_open: bool = False, length: Optional[Tuple[int, int]] = None,
                 nullable: bool = False, changed_output: str = ""):
        self.kind = kind  # number | integer | bool | string | enum | numbers | points
        self.default = default
        self.unit = unit
        self.lo, self.hi = lo, hi
        self.lo_open, self.hi_open = lo_open, hi_open
        self.choices = choices
        self.doc = doc
        self.length = length  # (min, max) items for numbers / points
        self.nullable = nullable
        # A key added with a change of what the generator makes at its
        # default: what changed. A dataset whose stored scene lacks the key
        # was made before (pipeline.same_scene); other keys added later, at
        # their default, describe the same scene.
        self.changed_output = changed_output

    def range_text(self) -> str:
        if self.kind == "enum":
            return "one of " + ", ".join('"%s"' % c for c in self.choices)
        if self.kind == "bool":
            return "true or false"
        if self.kind == "string":
            return "any string" + (" or null" if self.nullable else "")
        parts = []
        if self.lo is not None or self.hi is not None:
            lo = "-inf" if self.lo is None else _fmt(self.lo)
            hi = "inf" if self.hi is None else _fmt(self.hi)
            parts.append("%s%s, %s%s" % ("(" if self.lo_open or self.lo is None else "[", lo, hi,
                                          ")" if self.hi_open or self.hi is None else "]"))
        if self.kind in ("numbers", "points"):
            n0, n1 = self.length
            what = "numbers" if self.kind == "numbers" else "[x, y] points"
            cnt = ("%d" % n0) if n0 == n1 else ("%d to %d" % (n0, n1))
            parts.insert(0, "list of %s %s" % (cnt, what))
            if self.lo is not None or self.hi is not None:
                parts[1] = "each in " + parts[1]
        if self.nullable:
            parts.append("or null")
        return " ".join(parts) if parts else "any"


def _fmt(v: Any) -> str:
    if isinstance(v, float) and v.is_integer():
        return "%g" % v
    return str(v)


MARS_SOIL_RGB = [0.40, 0.21, 0.11]
MARS_DUST_RGB = [0.52, 0.30, 0.16]
MARS_ROCK_RGB = [0.15, 0.12, 0.10]
MARS_SKY_RGB = [0.80, 0.60, 0.42]

SCHEMA: Dict[str, Any] = {
    "name": F("string", "", doc="dataset name (defaults to the spec file name without .json)"),
    "seed": F("integer", 1, lo=0, hi=2**31 - 1, doc="seed of every random draw (terrain, rocks, trajectory, odometry, noise); `--seed` overrides it"),
    "terrain": {
        "size_x_m": F("number", 80.0, "m", 10, 400, doc="terrain extent along x (east), centred on the origin"),
        "size_y_m": F("number", 80.0, "m", 10, 400, doc="terrain extent along y (north), centred on the origin"),
        "relief": F("enum", "flat", choices=["flat", "hilly", "cratered", "heightmap"],
                    doc="relief model: flat (micro-relief only), hilly (multi-octave noise), cratered (crater population on a gentle undulation), heightmap (user file)"),
        "micro_relief": {
            "amplitude_m": F("number", 0.015, "m", 0, 0.2, doc="r.m.s. height of the cm-scale micro-relief added to every relief (geometry)"),
            "wavelength_m": F("number", 1.2, "m", 0.1, 10, doc="longest wavelength of the micro-relief (octaves halve it down to the fine mesh spacing x 4)"),
        },
        "hills": {
            "amplitude_m": F("number", 1.0, "m", 0, 30, doc="r.m.s. height of the hills (relief = hilly); the defaults tilt the rover 6-12 deg on the median acquisition, at most 19 deg on the paper17 paths (rover.max_tilt_deg)"),
            "wavelength_m": F("number", 30.0, "m", 2, 400, doc="wavelength of the first (largest) octave"),
            "octaves": F("integer", 4, "", 1, 8, doc="number of octaves, each half the wavelength of the previous one"),
            "persistence": F("number", 0.3, "", 0.1, 0.9, doc="amplitude ratio of successive octaves (at 0.5 each octave is about as steep as the previous one)"),
        },
        "craters": {
            "coverage": F("number", 0.35, "", 0, 2, doc="total crater area / terrain area (sum of pi D^2/4; >1 means overlapping generations)"),
            "diameter_min_m": F("number", 2.0, "m", 0.5, 100, doc="smallest crater rim diameter"),
            "diameter_max_m": F("number", 20.0, "m", 0.5, 200, doc="largest crater rim diameter"),
            "sfd_slope": F("number", 2.0, "", 1.0, 4.0, doc="b of the cumulative size-frequency law N(>=D) ~ D^-b"),
            "depth_ratio": F("number", 0.2, "", 0.02, 0.4, doc="rim-to-floor depth / D of a fresh crater"),
            "rim_ratio": F("number", 0.036, "", 0, 0.1, doc="rim height above the surroundings / D of a fresh crater"),
            "degraded_fraction": F("number", 0.5, "", 0, 1, doc="fraction of craters that are degraded (shallower, lower and smoother rim)"),
            "background_amplitude_m": F("number", 0.3, "m", 0, 10, doc="r.m.s. height of the gentle undulation under the craters (hills wavelength and octaves)"),
            "max_path_wall_slope_deg": F("number", 20.0, "deg", 1, 89, doc="a crater within 2 radii + 1 m of the rover's path whose steepest slope (bowl, rim or ejecta) is steeper is made shallower, depth and rim scaled together down to this slope, as a traverse avoids fresh steep walls (rover.max_tilt_deg)",
                                         changed_output="the craters near the path were eased"),
        },
        "heightmap": {
            "path": F("string", "", doc="EXR (channel Y, R or V) or PNG (8/16-bit grey or RGB) heightmap stretched over the terrain, row 0 = north; relative paths are relative to the spec file", nullable=False),
            "scale_m": F("number", 5.0, "m", 0, 1000, doc="height of the file's value 1.0 (PNG: white)"),
            "offset_m": F("number", 0.0, "m", -1000, 1000, doc="height added to the scaled file value"),
        },
        "mesh": {
            "fine_spacing_m": F("number", 0.03125, "m", 0.005, 0.5, doc="vertex spacing within fine_radius_m of the trajectory (rounded to tile_m / 2^k)"),
            "fine_radius_m": F("number", 6.0, "m", 0, 100, doc="distance from the trajectory inside which the fine spacing is used"),
            "mid_spacing_m": F("number", 0.125, "m", 0.01, 2, doc="vertex spacing within mid_radius_m of the trajectory"),
            "mid_radius_m": F("number", 14.0, "m", 0, 200, doc="distance from the trajectory inside which the mid spacing is used"),
            "coarse_spacing_m": F("number", 0.25, "m", 0.02, 4, doc="vertex spacing elsewhere"),
            "tile_m": F("number", 4.0, "m", 0.5, 40, doc="size of the square mesh tiles (LOD unit)"),
        },
    },
    "soil": {
        "color": F("numbers", list(MARS_SOIL_RGB), "linear RGB", 0, 1, length=(3, 3), doc="base reflectance of the soil"),
        "dust_color": F("numbers", list(MARS_DUST_RGB), "linear RGB", 0, 1, length=(3, 3), doc="reflectance of the bright dust patches mixed into the soil"),
        "dust_patches": F("number", 1.0, "", 0, 1, doc="strength of the mixing of dust_color into color in patches of metres to tens of metres (0: uniform colour)"),
        "albedo_variation": F("number", 0.35, "", 0, 1, doc="relative amplitude of the brightness variation at metre and decimetre scales"),
        "texture_detail": F("number", 1.6, "", 0, 3, doc="amplitude of the centimetre texture that stereo matching relies on: reflectance gain 1 + 1.1 x texture_detail x (noise - 0.5)"),
        "bump_strength": F("number", 0.35, "", 0, 1, doc="strength of the mm-scale shading bump"),
    },
    "rocks": {
        "mean_distance_m": F("number", 4.0, "m", 0.5, 50, doc="mean rock-to-rock distance d of the main population (paper: 2, 4, 6 m); its meaning is set by rocks.distance_meaning"),
        "distance_meaning": F("enum", "nearest_neighbour", choices=["nearest_neighbour", "spacing"],
                              doc="how mean_distance_m sets the density: \"nearest_neighbour\" = mean nearest-neighbour distance of a Poisson field (1 / (4 d^2) rocks per m^2), \"spacing\" = one rock per d x d square (1 / d^2 per m^2, 4 times denser; the reading under which the paper's CM works)"),
        "size_law": F("enum", "golombek", choices=["golombek", "uniform"],
                      doc="diameter distribution of the main population on [diameter_min_m, diameter_max_m]: \"golombek\" = the Mars size-frequency law (most rocks near the minimum), \"uniform\" = uniform"),
        "diameter_min_m": F("number", 0.2, "m", 0.05, 5, doc="smallest diameter of the main population (paper: 20 cm)"),
        "diameter_max_m": F("number", 1.0, "m", 0.05, 5, doc="largest diameter of the main population (paper: 1 m)"),
        "height_ratio_min": F("number", 0.3, "", 0.05, 1.5, doc="smallest height above ground / diameter"),
        "height_ratio_max": F("number", 0.6, "", 0.05, 1.5, doc="largest height above ground / diameter"),
        "elongation_max": F("number", 1.6, "", 1, 4, doc="largest ratio of the horizontal axes"),
        "burial_fraction": F("number", 0.25, "", 0, 0.8, doc="part of a rock's full height that is buried"),
        "color": F("numbers", list(MARS_ROCK_RGB), "linear RGB", 0, 1, length=(3, 3), doc="mean reflectance of rocks (distinct from the soil)"),
        "color_variation": F("number", 0.3, "", 0, 1, doc="relative rock-to-rock reflectance variation"),
        "prototypes": F("integer", 24, "", 1, 200, doc="number of distinct procedural rock shapes that instances draw from"),
        "path_clearance_m": F("number", 0.7, "m", 0, 10, doc="rocks of the main population are kept this far from the trajectory (the rover drives around rocks)"),
        "gravel": {
            "count_per_m2": F("number", 6.0, "1/m^2", 0, 200, doc="gravel pieces per square metre, placed within terrain.mesh.mid_radius_m of the trajectory"),
            "diameter_min_m": F("number", 0.03, "m", 0.005, 0.2, doc="smallest gravel diameter"),
            "diameter_max_m": F("number", 0.2, "m", 0.01, 0.2, doc="largest gravel diameter (< 20 cm: not catalogued)"),
        },
        "boulders": {
            "count_per_ha": F("number", 3.0, "1/ha", 0, 1000, doc="boulders per hectare (10^4 m^2)"),
            "diameter_min_m": F("number", 1.0, "m", 0.5, 10, doc="smallest boulder diameter"),
            "diameter_max_m": F("number", 2.5, "m", 0.5, 20, doc="largest boulder diameter"),
            "path_clearance_m": F("number", 3.0, "m", 0, 50, doc="boulders are kept this far from the trajectory"),
        },
    },
    "sun": {
        "rover": {
            "elevation_deg": F("number", 45.0, "deg", 5, 90, doc="sun elevation during the rover acquisitions (paper: 20, 45, 90 = zenith)"),
            "azimuth_deg": F("number", 135.0, "deg", 0, 360, hi_open=True, doc="sun azimuth during the rover acquisitions, clockwise from north"),
        },
        "orbital": {
            "elevation_deg": F("number", 45.0, "deg", 5, 90, doc="sun elevation of the orbital image (paper: 45)"),
            "azimuth_deg": F("number", 135.0, "deg", 0, 360, hi_open=True, doc="sun azimuth of the orbital image, clockwise from north"),
        },
        "angular_diameter_deg": F("number", 0.35, "deg", 0, 10, doc="apparent diameter of the sun disc (Mars: 0.35)"),
    },
    "sky": {
        "color": F("numbers", list(MARS_SKY_RGB), "linear RGB", 0, 1, length=(3, 3), doc="colour of the dusty sky"),
        "ambient_fraction": F("number", 0.25, "", 0, 2, doc="irradiance of the sky on a horizontal surface / irradiance of the sun at normal incidence"),
        "occlusion": F("bool", False, doc="true: the sky is a Cycles light (sky shadows, about 1.5x slower); false: analytic unoccluded ambient with a (1 + n_z)/2 view factor"),
    },
    "orbital": {
        "ortho_resolution_m": F("number", 0.25, "m", 0.05, 5, doc="orthoimage pixel size (HiRISE: 0.25)"),
        "oversample": F("integer", 4, "", 1, 8, doc="the orthoimage is rendered at resolution / oversample, then blurred and box-averaged"),
        "blur_sigma_px": F("number", 0.5, "px", 0, 5, doc="sigma of the Gaussian blur (HiRISE-like MTF), in output pixels"),
        "noise_sigma_dn": F("number", 60.0, "DN", 0, 5000, doc="sigma of the additive Gaussian noise, in 16-bit DN"),
        "gain_dn": F("number", 60000.0, "DN", 1, 65535, doc="DN of a white Lambertian surface lit by the sun at normal incidence"),
        "samples": F("integer", 4, "", 1, 4096, doc="Cycles samples per render pixel of the orthoimage (x oversample^2 per output pixel)"),
        "dtm_resolution_m": F("number", 1.0, "m", 0.1, 10, doc="DTM pixel size"),
    },
    "camera": {
        "width": F("integer", 640, "px", 16, 4096, doc="image width"),
        "height": F("integer", 512, "px", 16, 4096, doc="image height"),
        "hfov_deg": F("number", 60.0, "deg", 5, 150, doc="horizontal field of view (square pixels, principal point at the image centre)"),
        "baseline_m": F("number", 0.2, "m", 0.01, 2, doc="stereo baseline (left to right optical centre)"),
        "mast_height_m": F("number", 1.5, "m", 0.2, 5, doc="height of the PTU head (bench centre) above the rover origin"),
        "mast_x_m": F("number", 0.3, "m", -2, 2, doc="forward offset of the PTU head in the rover frame"),
        "noise_sigma_dn": F("number", 0.8, "DN", 0, 20, doc="sigma of the sensor noise added to the 8-bit images"),
        "exposure": F("number", 1.0, "", 0.05, 20, doc="exposure factor on top of the automatic exposure (flat soil mapped to mid-grey for the rover sun)"),
    },
    "trajectory": {
        "type": F("enum", "straight", choices=["straight", "arc", "random_turns", "waypoints"],
                  doc="straight line, circular arc, random turns, or a smooth path through waypoints"),
        "length_m": F("number", 40.0, "m", 0.3, 400, doc="path length (ignored for waypoints, whose length is the spline's)"),
        "heading_deg": F("number", 30.0, "deg", -360, 360, doc="initial heading, counter-clockwise from east"),
        "start": F("points", None, "m", -200, 200, length=(1, 1), nullable=True, doc="start point [[x, y]]; null centres the path on the terrain"),
        "arc_radius_m": F("number", 40.0, "m", 2, 10000, doc="radius of the arc (positive turns left)"),
        "arc_left": F("bool", True, doc="arc turns left (true) or right (false)"),
        "turn_every_m": F("number", 6.0, "m", 1, 100, doc="random_turns: distance between heading changes"),
        "max_turn_deg": F("number", 35.0, "deg", 0, 120, doc="random_turns: largest heading change at a turn"),
        "waypoints": F("points", [], "m", -200, 200, length=(0, 1000), doc="waypoints [[x, y], ...] (type waypoints: at least 2); a Catmull-Rom spline passes through them"),
        "speed_m_s": F("number", 0.05, "m/s", 0.001, 5, doc="driving speed (sets the time column)"),
        "margin_m": F("number", 12.0, "m", 0, 200, doc="the whole path must stay this far inside the terrain edge"),
    },
    "acquisition": {
        "mode": F("enum", "continuous", choices=["continuous", "panorama"],
                  doc="continuous: one fixed-PTU pair every step_m; panorama: three PTU pans every panorama_step_m"),
        "step_m": F("number", 0.30, "m", 0.01, 10, doc="continuous mode: distance between acquisitions (paper: 0.30)"),
        "pan_deg": F("number", 0.0, "deg", -180, 180, doc="continuous mode: PTU pan (positive left)"),
        "tilt_deg": F("number", -25.0, "deg", -90, 45, doc="PTU tilt (positive up) of both modes"),
        "panorama_step_m": F("number", 1.75, "m", 0.1, 50, doc="panorama mode: distance between panoramas (paper: 1.5-2)"),
        "panorama_coverage_deg": F("number", 150.0, "deg", 10, 360, doc="panorama mode: horizontal coverage of the three images (paper: 150)"),
        "ptu_move_s": F("number", 2.0, "s", 0, 100, doc="panorama mode: time between two images of a panorama"),
        "frames": F("numbers", None, "frame", 0, 10**7, length=(2, 2), nullable=True, doc="[A, B]: keep acquisitions A..B-1 only (renumbered from 0); null keeps all; `--frames A:B` overrides"),
    },
    "rover": {
        "wheelbase_m": F("number", 1.0, "m", 0.1, 5, doc="front-to-rear wheel distance (pitch from terrain)"),
        "track_m": F("number", 0.8, "m", 0.1, 5, doc="left-to-right wheel distance (roll from terrain)"),
        "max_tilt_deg": F("number", 30.0, "deg", 1, 60, doc="steepest tilt of the rover (from its wheel contacts) a path may have; a steeper one is refused, as no rover drives it"),
    },
    "odometry": {
        "scale_error_pct": F("number", 2.0, "%", -50, 50, doc="systematic error of the travelled distance"),
        "heading_drift_deg_per_m": F("number", 0.3, "deg/m", -20, 20, doc="systematic heading drift per metre travelled"),
        "position_noise_m_per_sqrt_m": F("number", 0.01, "m/sqrt(m)", 0, 1, doc="random-walk position noise (sigma after 1 m)"),
        "heading_noise_deg_per_sqrt_m": F("number", 0.1, "deg/sqrt(m)", 0, 10, doc="random-walk heading noise (sigma after 1 m)"),
    },
    "render": {
        "samples": F("integer", 2, "", 1, 4096, doc="Cycles samples per pixel of the rover images (the light is nearly noise-free: sun disc + analytic sky; samples mostly anti-alias)"),
        "max_bounces": F("integer", 0, "", 0, 16, doc="Cycles light bounces (0: sun + sky only)"),
        "cycles_seed": F("integer", 0, "", 0, 2**31 - 1, doc="Cycles sampling seed (fixed: identical pixels between runs)"),
        "threads": F("integer", 0, "", 0, 256, doc="render threads, 0 = all cores"),
    },
}


def _walk(schema: Dict[str, Any], prefix: str = ""):
    for k, v in schema.items():
        path = prefix + k
        if isinstance(v, dict):
            yield from _walk(v, path + ".")
        else:
            yield path, v


def changed_output_keys(schema: Dict[str, Any] = SCHEMA) -> List[Tuple[str, str]]:
    """(key path, what changed) of the keys added with a change of output (F.changed_output)."""
    return [(path, f.changed_output) for path, f in _walk(schema) if f.changed_output]


def defaults(schema: Dict[str, Any] = SCHEMA) -> Dict[str, Any]:
    out: Dict[str, Any] = {}
    for k, v in schema.items():
        out[k] = defaults(v) if isinstance(v, dict) else copy.deepcopy(v.default)
    return out


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _check_range(path: str, f: F, x: float) -> None:
    bad = False
    if f.lo is not None and (x < f.lo or (f.lo_open and x == f.lo)):
        bad = True
    if f.hi is not None and (x > f.hi or (f.hi_open and x == f.hi)):
        bad = True
    if bad:
        raise SpecError("%s: %s is out of range, allowed %s%s" % (path, _fmt(x), f.range_text(),
                                                                  (" " + f.unit) if f.unit else ""))


def _check_leaf(path: str, f: F, x: Any) -> Any:
    if x is None:
        if f.nullable:
            return None
        raise SpecError("%s: null is not allowed, expected %s" % (path, f.range_text()))
    if f.kind == "number":
        if not _is_number(x):
            raise SpecError("%s: expected a number in %s, got %s" % (path, f.range_text(), json.dumps(x)))
        _check_range(path, f, x)
        return float(x)
    if f.kind == "integer":
        if isinstance(x, float) and x.is_integer():
            x = int(x)
        if not isinstance(x, int) or isinstance(x, bool):
            raise SpecError("%s: expected an integer in %s, got %s" % (path, f.range_text(), json.dumps(x)))
        _check_range(path, f, x)
        return x
    if f.kind == "bool":
        if not isinstance(x, bool):
            raise SpecError("%s: expected true or false, got %s" % (path, json.dumps(x)))
        return x
    if f.kind == "string":
        if not isinstance(x, str):
            raise SpecError("%s: expected a string, got %s" % (path, json.dumps(x)))
        return x
    if f.kind == "enum":
        if x not in f.choices:
            raise SpecError("%s: %s is not allowed, expected %s" % (path, json.dumps(x), f.range_text()))
        return x
    if f.kind in ("numbers", "points"):
        if not isinstance(x, list):
            raise SpecError("%s: expected a %s, got %s" % (path, f.range_text(), json.dumps(x)))
        n0, n1 = f.length
        if not n0 <= len(x) <= n1:
            raise SpecError("%s: has %d items, expected a %s" % (path, len(x), f.range_text()))
        out = []
        for i, item in enumerate(x):
            ip = "%s[%d]" % (path, i)
            if f.kind == "numbers":
                if not _is_number(item):
                    raise SpecError("%s: expected a number in %s, got %s" % (ip, f.range_text(), json.dumps(item)))
                _check_range(ip, f, item)
                out.append(float(item))
            else:
                if not (isinstance(item, list) and len(item) == 2 and all(_is_number(c) for c in item)):
                    raise SpecError("%s: expected an [x, y] pair of numbers, got %s" % (ip, json.dumps(item)))
                for j, c in enumerate(item):
                    _check_range("%s[%d]" % (ip, j), f, c)
                out.append([float(item[0]), float(item[1])])
        return out
    raise AssertionError(f.kind)


def _merge(path: str, schema: Dict[str, Any], user: Any) -> Dict[str, Any]:
    if not isinstance(user, dict):
        raise SpecError("%s: expected an object with keys %s, got %s" % (path or "<root>", ", ".join(schema), json.dumps(user)[:60]))
    for k in user:
        if k.startswith("_comment") or k == "$comment":
            continue
        if k not in schema:
            raise SpecError("%s%s: unknown key (allowed here: %s)" % (path, k, ", ".join(schema)))
    out: Dict[str, Any] = {}
    for k, s in schema.items():
        p = path + k
        if isinstance(s, dict):
            out[k] = _merge(p + ".", s, user.get(k, {}))
        else:
            out[k] = _check_leaf(p, s, user[k]) if k in user else copy.deepcopy(s.default)
    return out


def resolve(user: Dict[str, Any], name: str = "", seed: Optional[int] = None,
            frames: Optional[Tuple[int, int]] = None) -> Dict[str, Any]:
    """Validate a user spec and return the resolved spec with every default filled in."""
    spec = _merge("", SCHEMA, user)
    if seed is not None:
        spec["seed"] = _check_leaf("seed (--seed)", SCHEMA["seed"], seed)
    if frames is not None:
        spec["acquisition"]["frames"] = _check_leaf("acquisition.frames (--frames)", SCHEMA["acquisition"]["frames"], list(frames))
    if not spec["name"]:
        spec["name"] = name or "scene"
    _cross_checks(spec)
    return spec


def apply_samples(s: Dict[str, Any], samples: Optional[int]) -> Dict[str, Any]:
    """Apply the `--samples` override (validated like render.samples)."""
    if samples is not None:
        s["render"]["samples"] = _check_leaf("render.samples (--samples)", SCHEMA["render"]["samples"], samples)
    return s


def _cross_checks(s: Dict[str, Any]) -> None:
    def order(a: str, b: str, lo: float, hi: float) -> None:
        if lo > hi:
            raise SpecError("%s: %g must not exceed %s = %g" % (a, lo, b, hi))

    r = s["rocks"]
    order("rocks.diameter_min_m", "rocks.diameter_max_m", r["diameter_min_m"], r["diameter_max_m"])
    order("rocks.height_ratio_min", "rocks.height_ratio_max", r["height_ratio_min"], r["height_ratio_max"])
    order("rocks.gravel.diameter_min_m", "rocks.gravel.diameter_max_m", r["gravel"]["diameter_min_m"], r["gravel"]["diameter_max_m"])
    order("rocks.boulders.diameter_min_m", "rocks.boulders.diameter_max_m", r["boulders"]["diameter_min_m"], r["boulders"]["diameter_max_m"])
    c = s["terrain"]["craters"]
    order("terrain.craters.diameter_min_m", "terrain.craters.diameter_max_m", c["diameter_min_m"], c["diameter_max_m"])
    if c["rim_ratio"] >= c["depth_ratio"]:
        raise SpecError("terrain.craters.rim_ratio: %g must be below terrain.craters.depth_ratio = %g" % (c["rim_ratio"], c["depth_ratio"]))
    m = s["terrain"]["mesh"]
    order("terrain.mesh.fine_spacing_m", "terrain.mesh.mid_spacing_m", m["fine_spacing_m"], m["mid_spacing_m"])
    order("terrain.mesh.mid_spacing_m", "terrain.mesh.coarse_spacing_m", m["mid_spacing_m"], m["coarse_spacing_m"])
    order("terrain.mesh.fine_radius_m", "terrain.mesh.mid_radius_m", m["fine_radius_m"], m["mid_radius_m"])
    if m["coarse_spacing_m"] > m["tile_m"]:
        raise SpecError("terrain.mesh.coarse_spacing_m: %g must not exceed terrain.mesh.tile_m = %g" % (m["coarse_spacing_m"], m["tile_m"]))
    if s["terrain"]["relief"] == "heightmap" and not s["terrain"]["heightmap"]["path"]:
        raise SpecError("terrain.heightmap.path: required when terrain.relief is \"heightmap\"")
    t = s["trajectory"]
    if t["type"] == "waypoints" and len(t["waypoints"]) < 2:
        raise SpecError("trajectory.waypoints: type \"waypoints\" needs at least 2 points, got %d" % len(t["waypoints"]))
    fr = s["acquisition"]["frames"]
    if fr is not None:
        if any(not float(v).is_integer() for v in fr) or fr[0] >= fr[1]:
            raise SpecError("acquisition.frames: expected integers [A, B] with A < B, got %s" % json.dumps(fr))
        s["acquisition"]["frames"] = [int(fr[0]), int(fr[1])]
    o = s["orbital"]
    for k in ("size_x_m", "size_y_m"):
        n = s["terrain"][k] / o["ortho_resolution_m"]
        if abs(n - round(n)) > 1e-6:
            raise SpecError("orbital.ortho_resolution_m: %g must divide terrain.%s = %g" % (o["ortho_resolution_m"], k, s["terrain"][k]))
        n = s["terrain"][k] / o["dtm_resolution_m"]
        if abs(n - round(n)) > 1e-6:
            raise SpecError("orbital.dtm_resolution_m: %g must divide terrain.%s = %g" % (o["dtm_resolution_m"], k, s["terrain"][k]))
    half = min(s["terrain"]["size_x_m"], s["terrain"]["size_y_m"]) / 2
    if t["margin_m"] >= half:
        raise SpecError("trajectory.margin_m: %g must be below half the terrain size (%g m)" % (t["margin_m"], half))


def load(path: str, seed: Optional[int] = None, frames: Optional[Tuple[int, int]] = None) -> Dict[str, Any]:
    """Read, validate and resolve a scene spec file."""
    import os
    try:
        with open(path) as f:
            user = json.load(f)
    except OSError as e:
        raise SpecError("%s: cannot read (%s)" % (path, e.strerror))
    except json.JSONDecodeError as e:
        raise SpecError("%s: not valid JSON (line %d column %d: %s)" % (path, e.lineno, e.colno, e.msg))
    name = os.path.splitext(os.path.basename(path))[0]
    spec = resolve(user, name=name, seed=seed, frames=frames)
    hp = spec["terrain"]["heightmap"]["path"]
    if hp and not os.path.isabs(hp):
        spec["terrain"]["heightmap"]["path"] = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(path)), hp))
    if spec["terrain"]["relief"] == "heightmap" and not os.path.isfile(spec["terrain"]["heightmap"]["path"]):
        raise SpecError("terrain.heightmap.path: file %s does not exist" % spec["terrain"]["heightmap"]["path"])
    if spec["terrain"]["relief"] == "heightmap":
        from .images import read_heightmap
        try:
            read_heightmap(spec["terrain"]["heightmap"]["path"])
        except ValueError as e:
            raise SpecError("terrain.heightmap.path: %s" % e)
    return spec


def markdown_table() -> str:
    """The key table of docs/scene-spec.md, generated from SCHEMA."""
    lines = ["| key | type | unit | default | allowed | meaning |", "|---|---|---|---|---|---|"]
    for path, f in _walk(SCHEMA):
        d = json.dumps(f.default)
        lines.append("| `%s` | %s | %s | `%s` | %s | %s |" % (path, f.kind, f.unit or "—", d, f.range_text().replace("|", "\\|"), f.doc.replace("|", "\\|")))
    return "\n".join(lines) + "\n"

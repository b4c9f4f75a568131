#!/usr/bin/python3
"""How many rocks a scene's path passes, against what its density promises.

    path_rocks.py SCENE.json [--seeds 26-35] [--min-diameter-m 0.3] [--radius-m 9]

For each seed (default: the scene's own), the main rocks of at least
--min-diameter-m within --radius-m of the planned path, counted on the
generator's own placement (generator/alper_gen, numpy only, no rendering),
beside the expectation: the density times the share of sizes above the
limit times the area within the radius of the path. A single 40 m path is a
small sample of its field: cm_sparse's (seed 26) holds 13 rocks >= 0.3 m
within 9 m where 23.7 are expected (docs/cm.md, "Low density"). Run with
Debian's Python (numpy): /usr/bin/python3.
"""
import argparse
import json
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "generator"))
from alper_gen import rocks, trajectory  # noqa: E402
from alper_gen import spec as spec_mod  # noqa: E402
from alper_gen.terrain import Terrain  # noqa: E402


def seeds_arg(text):
    a, _, b = text.partition("-")
    try:
        lo, hi = int(a), int(b or a)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--seeds: '{text}' is not N or N-M")
    if hi < lo:
        raise argparse.ArgumentTypeError(f"--seeds: '{text}' ends before it starts")
    return list(range(lo, hi + 1))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scene")
    ap.add_argument("--seeds", type=seeds_arg)
    ap.add_argument("--min-diameter-m", type=float, default=0.3)
    ap.add_argument("--radius-m", type=float, default=9.0)
    a = ap.parse_args()
    try:
        with open(a.scene) as f:
            user = json.load(f)
    except (OSError, json.JSONDecodeError) as e:
        sys.exit(f"path_rocks.py: {a.scene}: {e}")
    for seed in a.seeds or [None]:
        try:
            spec = spec_mod.resolve(dict(user, **({"seed": seed} if seed is not None else {})),
                                    name=user.get("name", "scene"))
        except spec_mod.SpecError as e:
            sys.exit(f"path_rocks.py: {a.scene}: {e}")
        path = trajectory.plan_path(spec)
        pop = rocks.populations(spec, Terrain(spec), path)
        r = spec["rocks"]
        main = (pop["kind"] == 1) & (pop["diameter"] >= a.min_diameter_m)
        near = int(np.sum(rocks._path_distance(path, pop["x"][main], pop["y"][main]) <= a.radius_m))
        # Area within the radius of the path: length x width plus the end caps.
        length = float(np.sum(np.hypot(*np.diff(path, axis=0).T)))
        area = 2 * a.radius_m * length + math.pi * a.radius_m ** 2
        lo, hi = r["diameter_min_m"], r["diameter_max_m"]
        if r["size_law"] == "uniform":
            share = max(0.0, hi - max(lo, a.min_diameter_m)) / (hi - lo)
        else:
            share = float(np.mean(pop["diameter"][pop["kind"] == 1] >= a.min_diameter_m))
        expected = pop["stats"]["main_density_per_m2"] * share * area
        print(f"seed {spec['seed']}: {near} rocks >= {a.min_diameter_m:g} m within {a.radius_m:g} m of the "
              f"{length:.0f} m path, {expected:.1f} expected ({near / expected:.0%})", flush=True)


if __name__ == "__main__":
    main()

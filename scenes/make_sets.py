#!/usr/bin/python3
"""Writes scenes/table1/*.json, scenes/paper17/*.json, scenes/train/*.json,
scenes/heldout/*.json and scenes/sets/*.json.

Re-run after changing the study design; the JSON files are committed.
Table 1 of the paper: sun inclination 20 / 45 / 90 deg x mean rock-to-rock
distance 2 / 4 / 6 m x relief flat / hilly / cratered (27 scenes, one seed, a
30 m straight continuous traverse each, 100 stereo pairs: the 27 render in
about 1.5 h on 2 cores). paper17: 17 datasets around a
nominal scene (sun 45 deg, 4 m, flat, 40 m straight, continuous), varying one
or two factors at a time and the trajectory (straight, arc, random turns,
waypoints; continuous or panorama; 15-40 m). See docs/generator.md.
"""
import json
import os

HERE = os.path.dirname(os.path.abspath(__file__))


def write(path, obj):
    with open(os.path.join(HERE, path), "w") as f:
        json.dump(obj, f, indent=2)
        f.write("\n")


def scene(name, seed, sun, dist, relief, traj, acq=None, comment=""):
    s = {"_comment": comment, "name": name, "seed": seed,
         "terrain": {"relief": relief},
         # The spacing reading with uniform sizes is the one that fits the
         # paper's CM and TPT results (docs/cm.md), as in scenes/default.json.
         "rocks": {"mean_distance_m": dist, "distance_meaning": "spacing",
                   "size_law": "uniform"},
         "sun": {"rover": {"elevation_deg": sun}, "orbital": {"elevation_deg": 45}},
         "trajectory": traj}
    if acq:
        s["acquisition"] = acq
    return s


# One seed and one path for every cell: the factors change, the terrain's
# noise does not.
T1_TRAJ = {"type": "straight", "length_m": 30.0, "heading_deg": 30}
table1 = []
for sun in (20, 45, 90):
    for dist in (2, 4, 6):
        for relief in ("flat", "hilly", "cratered"):
            name = "t1_sun%02d_d%d_%s" % (sun, dist, relief)
            write("table1/%s.json" % name, scene(name, 1, sun, dist, relief, T1_TRAJ,
                                                 comment="Paper Table 1 cell: sun %d deg, mean rock distance %d m, %s" % (sun, dist, relief)))
            table1.append("table1/%s.json" % name)

PANO = {"mode": "panorama"}
P17 = [
    ("nominal", 45, 4, "flat", {"type": "straight", "length_m": 40.0, "heading_deg": 30}, None),
    ("arc", 45, 4, "flat", {"type": "arc", "length_m": 35.0, "arc_radius_m": 25.0, "heading_deg": 0}, None),
    ("turns", 45, 4, "flat", {"type": "random_turns", "length_m": 30.0, "heading_deg": 60}, None),
    ("pano", 45, 4, "flat", {"type": "straight", "length_m": 40.0, "heading_deg": 30}, PANO),
    ("sun20", 20, 4, "flat", {"type": "straight", "length_m": 40.0, "heading_deg": -20}, None),
    ("zenith", 90, 4, "flat", {"type": "straight", "length_m": 40.0, "heading_deg": 120}, None),
    ("dense", 45, 2, "flat", {"type": "straight", "length_m": 30.0, "heading_deg": 10}, None),
    ("sparse", 45, 6, "flat", {"type": "straight", "length_m": 40.0, "heading_deg": 200}, None),
    ("hilly", 45, 4, "hilly", {"type": "straight", "length_m": 40.0, "heading_deg": 30}, None),
    ("cratered", 45, 4, "cratered", {"type": "straight", "length_m": 40.0, "heading_deg": 30}, None),
    ("hilly_sun20", 20, 4, "hilly", {"type": "arc", "length_m": 30.0, "arc_radius_m": 30.0, "arc_left": False, "heading_deg": 90}, None),
    ("cratered_sun20", 20, 4, "cratered", {"type": "straight", "length_m": 25.0, "heading_deg": 45}, None),
    ("cratered_sparse", 45, 6, "cratered", {"type": "random_turns", "length_m": 40.0, "heading_deg": 0}, None),
    ("hilly_dense_turns", 45, 2, "hilly", {"type": "random_turns", "length_m": 20.0, "heading_deg": 135}, None),
    ("zenith_sparse_arc", 90, 6, "flat", {"type": "arc", "length_m": 30.0, "arc_radius_m": 20.0, "heading_deg": -45}, None),
    ("pano_cratered", 45, 4, "cratered", {"type": "straight", "length_m": 30.0, "heading_deg": 75}, PANO),
    ("pano_hilly_sun20_wp", 20, 4, "hilly",
     {"type": "waypoints", "waypoints": [[-12, -6], [-4, 2], [4, 0], [10, 7]]}, PANO),
]
paper = []
for i, (tag, sun, dist, relief, traj, acq) in enumerate(P17):
    name = "p17_%02d_%s" % (i + 1, tag)
    write("paper17/%s.json" % name, scene(name, 100 + i, sun, dist, relief, traj, acq,
                                          comment="Paper set %d/17: %s" % (i + 1, tag)))
    paper.append("paper17/%s.json" % name)

# Generalisation sets: parameters of the localisers are chosen on "train"
# and reported on "heldout", whose seeds, cells (relief, sun, rock spacing)
# and trajectory types none of the studies above uses, and which nobody tunes
# on. Each is 30 m long (100 stereo pairs, 5 in panorama mode).
GEN = {
    "train": [
        ("flat_d3_sun35_turns", 7101, 35, 3, "flat", {"type": "random_turns", "length_m": 30.0, "heading_deg": 250}, None),
        ("hilly_d4_sun55_straight", 7102, 55, 4, "hilly", {"type": "straight", "length_m": 30.0, "heading_deg": 160}, None),
        ("cratered_d3_sun40_arc", 7103, 40, 3, "cratered", {"type": "arc", "length_m": 30.0, "arc_radius_m": 22.0, "heading_deg": 80}, None),
        ("flat_d2_sun50_straight", 7104, 50, 2, "flat", {"type": "straight", "length_m": 30.0, "heading_deg": 35}, None),
        ("flat_d3_sun75_turns", 7105, 75, 3, "flat", {"type": "random_turns", "length_m": 30.0, "heading_deg": 120}, None),
    ],
    "heldout": [
        ("flat_d2.5_sun70_arc", 8201, 70, 2.5, "flat", {"type": "arc", "length_m": 30.0, "arc_radius_m": 18.0, "arc_left": False, "heading_deg": 300}, None),
        ("hilly_d3.5_sun30_turns", 8202, 30, 3.5, "hilly", {"type": "random_turns", "length_m": 30.0, "heading_deg": 20}, None),
        ("cratered_d2_sun60_straight", 8203, 60, 2, "cratered", {"type": "straight", "length_m": 30.0, "heading_deg": 215}, None),
        ("hilly_d6_sun50_straight", 8204, 50, 6, "hilly", {"type": "straight", "length_m": 30.0, "heading_deg": 105}, None),
    ],
}
NOTES = {
    "flat_d2_sun50_straight": "the dense cell, where chance alignments are likeliest",
    "flat_d3_sun75_turns": "high sun: short shadows, little shading",
}
gen_sets = {}
for set_name, cells in GEN.items():
    gen_sets[set_name] = []
    for tag, seed, sun, dist, relief, traj, acq in cells:
        name = "%s_%s" % (set_name, tag.replace(".", "p"))
        comment = "Generalisation set '%s': %s, sun %d deg, one rock per %g m x %g m, %s" % (
            set_name, relief, sun, dist, dist, traj["type"])
        if tag in NOTES:
            comment += " (%s)" % NOTES[tag]
        write("%s/%s.json" % (set_name, name), scene(name, seed, sun, dist, relief, traj, acq, comment=comment))
        gen_sets[set_name].append("%s/%s.json" % (set_name, name))

# Sun sensitivity against the soil's albedo contrast: the Table 1 flat,
# 4 m cells (albedo variation 0.35, dust patches 1) beside the same scene
# with less albedo contrast (0.1, 0.3) and none (0, 0), where shading and
# shadows alone carry the rover-orbital match.
sun_albedo = []
for sun in (20, 45, 90):
    sun_albedo.append("table1/t1_sun%02d_d4_flat.json" % sun)
    for tag, variation, dust in (("low", 0.1, 0.3), ("none", 0.0, 0.0)):
        name = "sa_sun%02d_d4_flat_albedo_%s" % (sun, tag)
        cell = scene(name, 1, sun, 4, "flat", T1_TRAJ,
                     comment="Sun x albedo cell: the Table 1 cell sun %d deg, 4 m, flat, with soil albedo variation %g "
                             "and dust patches %g" % (sun, variation, dust))
        cell["soil"] = {"albedo_variation": variation, "dust_patches": dust}
        write("sun_albedo/%s.json" % name, cell)
        sun_albedo.append("sun_albedo/%s.json" % name)

# The study test's two cells: the tiny scene at two suns and spacings.
with open(os.path.join(HERE, "tiny.json")) as f:
    TINY = json.load(f)
study_tiny = []
for sun, dist in ((20, 2.0), (90, 3.0)):
    name = "study_tiny_sun%02d_d%g" % (sun, dist)
    cell = json.loads(json.dumps(TINY))
    cell.update({"_comment": "Study test cell: the tiny scene at sun %d deg, one rock per %g m" % (sun, dist),
                 "name": name})
    cell["rocks"]["mean_distance_m"] = dist
    cell["sun"] = {"rover": {"elevation_deg": sun}}
    write("study_tiny/%s.json" % name, cell)
    study_tiny.append("study_tiny/%s.json" % name)

write("sets/table1.json", {"_comment": "Paper Table 1 matrix (27 scenes)", "scenes": table1})
write("sets/paper17.json", {"_comment": "17-dataset paper set (docs/generator.md)", "scenes": paper})
write("sets/default.json", {"_comment": "the embedded default scene", "scenes": ["default.json"]})
write("sets/train.json", {"_comment": "generalisation: the scenes parameters are chosen on", "scenes": gen_sets["train"]})
write("sets/heldout.json", {"_comment": "generalisation: the scenes figures are reported on, never tuned on", "scenes": gen_sets["heldout"]})
write("sets/tiny.json", {"_comment": "tiny test scene", "scenes": ["tiny.json"]})
write("sets/sun_albedo.json", {"_comment": "sun elevation x soil albedo contrast on the flat 4 m Table 1 cell", "scenes": sun_albedo})
write("sets/study_tiny.json", {"_comment": "the study test's two tiny cells", "scenes": study_tiny})

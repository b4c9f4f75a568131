#!/usr/bin/env python3
"""TPT's targets from campaign results (docs/tpt.md "Measured").

    tpt_targets.py DIR [DIR...]

For every TPT run of each campaign's runs.csv:
- first estimates (one-frame sub-segments, campaign/studies/tpt_initial.json):
  per dataset and operator noise, the estimates with >= 3 tie-points
  (`inliers`) and those with 2 (degraded), mean position and heading error;
- trajectories (campaign/studies/tpt_traverse.json): TPT's error at the end
  of the sub-segment (`final_error_xy_m`, with pose.propagate the last fix
  moved by odometry) against the run's own dead-reckoning error
  (`final_dr_error_xy_m`): share of runs where TPT is below, mean of both in
  % of the distance, over all runs and over the runs whose dead reckoning
  ends 2-9 % off. A run without any estimate counts as not below.
"""
import csv
import math
import os
import sys
from collections import defaultdict


def num(s):
    try:
        return float(s)
    except ValueError:
        return math.nan


def mean(v):
    return sum(v) / len(v) if v else math.nan


def read(path):
    with open(os.path.join(path, "runs.csv"), newline="") as f:
        return [r for r in csv.DictReader(f) if r["method"] == "tpt"]


def first_estimates(runs):
    groups = defaultdict(list)
    for r in runs:
        groups[(r["dataset"], num(r["feature_noise_px"]), num(r["orbital_noise_px"]))].append(r)
    print("| dataset | clicks px | orbital px | runs | >= 3 tie-points: n, mean m, mean deg "
          "| 2 tie-points: n, mean m, mean deg | no estimate |")
    print("|---|---|---|---|---|---|---|")
    pooled = defaultdict(lambda: ([], [], [], []))
    for (ds, fpx, opx), rs in sorted(groups.items()):
        three = [r for r in rs if r["estimated"] == "1" and int(r["inliers"]) >= 3]
        two = [r for r in rs if r["estimated"] == "1" and int(r["inliers"]) == 2]
        none = sum(r["estimated"] != "1" for r in rs)
        e3 = [num(r["error_xy_m"]) for r in three]
        y3 = [abs(num(r["error_yaw_deg"])) for r in three]
        e2 = [num(r["error_xy_m"]) for r in two]
        y2 = [abs(num(r["error_yaw_deg"])) for r in two]
        p = pooled[(fpx, opx)]
        p[0].extend(e3), p[1].extend(y3), p[2].extend(e2), p[3].extend(y2)
        print(f"| {ds} | {fpx:g} | {opx:g} | {len(rs)} | {len(three)}, {mean(e3):.3f}, {mean(y3):.2f} "
              f"| {len(two)}, {mean(e2):.2f}, {mean(y2):.1f} | {none} |")
    print()
    print("| all datasets | clicks px | orbital px | >= 3 tie-points: n, mean m, mean deg | 2 tie-points: n, mean m, mean deg |")
    print("|---|---|---|---|---|")
    for (fpx, opx), (e3, y3, e2, y2) in sorted(pooled.items()):
        print(f"| | {fpx:g} | {opx:g} | {len(e3)}, {mean(e3):.3f}, {mean(y3):.2f} "
              f"| {len(e2)}, {mean(e2):.2f}, {mean(y2):.1f} |")


def trajectories(runs):
    groups = defaultdict(list)
    for r in runs:
        groups[r["dataset"]].append(r)
    groups["all"] = list(runs)
    print("| dataset | runs | TPT below DR | TPT at the end, % of distance | DR, % | "
          "DR 2-9 %: runs, TPT below, TPT %, DR % | no estimate |")
    print("|---|---|---|---|---|---|---|")
    for ds, rs in sorted(groups.items(), key=lambda kv: (kv[0] == "all", kv[0])):
        def stats(sel):
            below = sum(num(r["final_error_xy_m"]) < num(r["final_dr_error_xy_m"]) for r in sel)
            pct = [100 * num(r["final_error_xy_m"]) / num(r["segment_length_m"]) for r in sel
                   if not math.isnan(num(r["final_error_xy_m"]))]
            dr = [100 * num(r["final_dr_error_xy_m"]) / num(r["segment_length_m"]) for r in sel]
            return below, mean(pct), mean(dr)
        b, p, d = stats(rs)
        band = [r for r in rs
                if 2 <= 100 * num(r["final_dr_error_xy_m"]) / num(r["segment_length_m"]) <= 9]
        bb, bp, bd = stats(band)
        none = sum(r["estimated"] != "1" for r in rs)
        print(f"| {ds} | {len(rs)} | {b}/{len(rs)} = {100 * b / len(rs):.0f} % | {p:.2f} | {d:.2f} "
              f"| {len(band)}, {bb}/{len(band)} = {100 * bb / max(len(band), 1):.0f} %, {bp:.2f}, {bd:.2f} "
              f"| {none} |")


def main():
    if len(sys.argv) < 2:
        sys.exit("usage: tpt_targets.py CAMPAIGN_DIR [CAMPAIGN_DIR...]")
    for d in sys.argv[1:]:
        runs = read(d)
        print(f"## {d}: {len(runs)} TPT runs\n")
        if runs and all(r["first_frame"] == r["last_frame"] for r in runs):
            first_estimates(runs)
        else:
            trajectories(runs)
        print()


if __name__ == "__main__":
    main()

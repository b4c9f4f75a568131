#!/usr/bin/python3
"""Trajectory plot of `alper localize`: ground truth, dead reckoning, each
localiser's fixes and the navigation solution, over the orbital orthoimage.

usage: plot_localize.py DATASET OUT   (reads OUT/<method>.csv, writes OUT/trajectories.png)
"""
import csv
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.image as mpimg  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402

COLORS = {"tpt": "#1f5fa8", "cm": "#2a9d3a", "dicor": "#8e44ad", "dr": "#888888"}


def read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def main():
    if len(sys.argv) != 3:
        print("usage: plot_localize.py DATASET OUT", file=sys.stderr)
        sys.exit(2)
    dataset, out = sys.argv[1], sys.argv[2]
    with open(os.path.join(out, "summary.json")) as f:
        summary = json.load(f)
    with open(os.path.join(dataset, "orbital", "ortho.json")) as f:
        geo = json.load(f)
    ortho = mpimg.imread(os.path.join(dataset, "orbital", "ortho.png"))
    x0, y0, res = geo["x0"], geo["y0"], geo["resolution_m"]
    extent = [x0, x0 + geo["width"] * res, y0 - geo["height"] * res, y0]

    fig, ax = plt.subplots(figsize=(8, 8))
    ax.imshow(ortho, cmap="gray", extent=extent, interpolation="nearest")
    first = None
    for method in summary["methods"]:
        rows = read(os.path.join(out, method + ".csv"))
        if first is None:
            first = rows
            ax.plot([float(r["gt_x"]) for r in rows], [float(r["gt_y"]) for r in rows], "-",
                    color="#f0c000", lw=2.5, label="ground truth")
            ax.plot([float(r["input_x"]) for r in rows], [float(r["input_y"]) for r in rows], "--",
                    color="#e03030", lw=1.5, label="dead reckoning")
        if method == "dr":
            continue
        fixes = [r for r in rows if r["estimated"] == "1"]
        color = COLORS.get(method, "#000000")
        if fixes:
            ax.plot([float(r["x"]) for r in fixes], [float(r["y"]) for r in fixes], "o", ms=5,
                    mfc="none", color=color, label=f"{method} fixes ({len(fixes)})")
        ax.plot([float(r["nav_x"]) for r in rows], [float(r["nav_y"]) for r in rows], ":", color=color,
                lw=1.2, label=f"{method} navigation")
    if first:
        xs = [float(r[k]) for r in first for k in ("gt_x", "input_x")]
        ys = [float(r[k]) for r in first for k in ("gt_y", "input_y")]
        pad = 6
        ax.set_xlim(min(xs) - pad, max(xs) + pad)
        ax.set_ylim(min(ys) - pad, max(ys) + pad)
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_title(f"{summary['dataset']}: trajectories over the orbital orthoimage")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    path = os.path.join(out, "trajectories.png")
    fig.savefig(path, dpi=110)
    print(f"plot: {path}")


if __name__ == "__main__":
    main()

#!/usr/bin/python3
"""Tables and figures of a campaign: `alper report DIR` (docs/campaigns.md).

Reads DIR/runs.csv and DIR/summary.json, writes DIR/summary.md and PNG
figures in the form of the ALPER paper (Figures 6, 8-11).
"""
import csv
import json
import math
import os
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def fail(msg):
    print(f"alper report: error: {msg}", file=sys.stderr)
    sys.exit(1)


def read_runs(path):
    if not os.path.isfile(path):
        fail(f"{path}: file not found (is this a campaign output folder?)")
    with open(path, newline="") as f:
        text = f.read()
    lines = text.split("\n")
    if text and not text.endswith("\n"):
        lines = lines[:-1]  # a cut last line: drop it, as the C++ reader does
    rows = list(csv.DictReader([l for l in lines if l]))
    for i, r in enumerate(rows):
        try:
            for k in ("error_xy_m", "error_yaw_deg", "input_error_xy_m", "initial_offset_m",
                      "initial_heading_deg", "step_error_m", "feature_noise_px",
                      "dr_distance_m", "final_error_xy_m", "final_dr_error_xy_m", "runtime_ms"):
                r[k] = float(r[k])
            r["estimated"] = r["estimated"] == "1"
        except (KeyError, ValueError) as e:
            fail(f"{path}:{i + 2}: bad or missing cell ({e})")
    return rows


def pct(x):
    return f"{100 * x:.1f} %"


def fmt(x, unit=""):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "–"
    # Below a nanometre (or nano-degree) is rounding: dead reckoning's spread
    # of a constant offset came out as 7e-15.
    return f"{0.0 if abs(x) < 1e-9 else x:.3g}{unit}"


def fmt_rate(x):
    """A throughput: whole numbers from 100 on (%.3g wrote 1880 as 1.88e+03)."""
    if x is None or math.isnan(x):
        return "–"
    return f"{x:.0f}" if x >= 100 else f"{x:.3g}"


def metrics_table(title, groups):
    out = [f"### {title}", "",
           "| group | runs | estimation rate | success, of the estimates | success, of the runs | mean error (m) | std (m) "
           "| median (m) | mean yaw error (deg) | > 10 m, of the estimates | > 10 m, of the runs | runs/s/core |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, m in groups:
        # The targets count wrong estimates over the runs (the regress
        # baselines' wrong_rate_runs); the repartition is over the estimates.
        wrong_runs = m.get("wrong_rate_runs")
        # Shares of the estimates mean nothing without one (summary.json holds 0).
        of_estimates = pct if m["estimates"] else (lambda x: "–")
        # The paper's success rate is over the runs: a run with no estimate
        # is no success (summary.json's success_rate_runs).
        out.append(f"| {name} | {m['runs']} | {pct(m['estimation_rate'])} | {of_estimates(m['success_rate'])} | "
                   f"{pct(m['success_rate_runs'])} | "
                   f"{fmt(m['mean_error_m'])} | {fmt(m['std_error_m'])} | {fmt(m['median_error_m'])} | "
                   f"{fmt(m['mean_yaw_error_deg'])} | {of_estimates(m['repartition']['above_10m'])} | "
                   f"{'–' if wrong_runs is None else f'{100 * wrong_runs:.2f} %'} | {fmt_rate(m.get('runs_per_core_second'))} |")
    return out + [""]


def noise_label(n):
    parts = [f"off {n['initial_offset_m']:g} m"]
    if n["initial_heading_deg"]:
        parts.append(f"hdg {n['initial_heading_deg']:g}°")
    if n["step_error_m"]:
        parts.append(f"step {n['step_error_m']:g} m")
    if n.get("step_heading_deg"):
        parts.append(f"step {n['step_heading_deg']:g}°")
    if n.get("scale_error_pct"):
        parts.append(f"scale {n['scale_error_pct']:g} %")
    if n.get("heading_drift_deg_per_m"):
        parts.append(f"drift {n['heading_drift_deg_per_m']:g}°/m")
    if n["feature_noise_px"]:
        parts.append(f"feat {n['feature_noise_px']:g} px")
    return ", ".join(parts)


KNOB_LABELS = {"initial_offset_m": "initial position offset (m)", "initial_heading_deg": "initial heading error (deg)",
               "step_error_m": "step error (m)", "step_heading_deg": "step heading error (deg)",
               "scale_error_pct": "odometry scale error (%)", "heading_drift_deg_per_m": "heading drift (deg/m)",
               "feature_noise_px": "visual feature error (px)", "orbital_noise_px": "orbital click error (px)"}


def varying_knob(groups):
    """The one noise knob that differs between the configurations, or None
    (none or several: the configurations are then categories)."""
    knobs = [k for k in KNOB_LABELS if len({g["noise"].get(k, 0) for g in groups}) > 1]
    return knobs[0] if len(knobs) == 1 else None


def figure_error_vs_noise(summary, out_dir):
    """Figures 8 and 10: mean error with std bars per noise configuration, on
    the knob's own axis when one knob alone varies."""
    files = []
    for method, m in summary["methods"].items():
        groups = m["per_noise"]
        if not groups:
            continue
        knob = varying_knob(groups)
        width = max(6, 1.1 * len(groups) + 2) + 2.2  # the legend's column
        fig, ax = plt.subplots(figsize=(width, 4.2))
        xs = range(len(groups))
        if knob:
            values = [g["noise"].get(knob, 0) for g in groups]
            if len(set(values)) == len(values):
                xs = values
        means = [g["mean_error_m"] if g["mean_error_m"] is not None else float("nan") for g in groups]
        stds = [g["std_error_m"] if g["std_error_m"] is not None else 0 for g in groups]
        # An error is never negative: the bar below the mean stops at 0 m.
        below = [min(s, m) if not math.isnan(m) else 0 for s, m in zip(stds, means)]
        bar_width = 0.6 * (min(b - a for a, b in zip(sorted(xs), sorted(xs)[1:])) if len(xs) > 1 else 1)
        ax.bar(xs, means, width=bar_width, yerr=[below, stds], capsize=4, color="#c1440e", ecolor="black",
               label="mean error ± std")
        # Under the bars and the rates: a dotted line, so that it hides no marker.
        ax.axhline(summary["success_threshold_m"], color="grey", ls=":", lw=1, zorder=0,
                   label=f"success threshold {summary['success_threshold_m']:g} m")
        # The threshold at most 60 % up the error axis, where it cannot be taken
        # for the rates' 100 % (which sit at the top of theirs).
        tops = [m + s for m, s in zip(means, stds) if not math.isnan(m)]
        ax.set_ylim(0, max([1.7 * summary["success_threshold_m"]] + [1.1 * t for t in tops]))
        ax.set_xticks(list(xs))
        # Two knobs a line: a campaign's five-knob labels, slanted, squeezed the plot.
        def wrapped(label):
            parts = label.split(", ")
            return "\n".join(", ".join(parts[i:i + 2]) for i in range(0, len(parts), 2))
        if knob and not isinstance(xs, range):
            ax.set_xticklabels([f"{x:g}" for x in xs], fontsize=8)
            ax.set_xlabel(KNOB_LABELS[knob])
        else:
            ax.set_xticklabels([wrapped(noise_label(g["noise"])) for g in groups], fontsize=7)
        ax.set_ylabel("position error (m)")
        ax2 = ax.twinx()
        ax2.plot(list(xs), [100 * g["success_rate"] for g in groups], "o-", color="#1f5fa8",
                 label="success, of the estimates")
        ax2.plot(list(xs), [100 * g["success_rate_runs"] for g in groups], "^:", color="#7b2cbf",
                 label="success, of the runs")
        ax2.plot(list(xs), [100 * g["estimation_rate"] for g in groups], "s--", color="#2a9d3a", label="estimation rate")
        ax2.set_ylim(0, 105)
        ax2.set_ylabel("rate (%)")
        # One legend for both axes, beside the plot: inside it hid the rates
        # at 100 %, above it ran into the title.
        handles = ax.get_legend_handles_labels()[0] + ax2.get_legend_handles_labels()[0]
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.12, 1.0), fontsize=8, frameon=False)
        ax.set_title(f"{method.upper()}: pose estimation error vs input noise")
        fig.tight_layout()
        name = f"error_vs_noise_{method}.png"
        fig.savefig(os.path.join(out_dir, name), dpi=110)
        plt.close(fig)
        files.append(name)
    return files


def figure_repartition(summary, out_dir):
    """Figure 9: where the runs of each method end, as shares of the runs: the
    error classes of the estimates and, on its own, no estimate (a method
    that estimates in half of its runs is not all green)."""
    methods = list(summary["methods"])
    if not methods:
        return []
    keys = [("below_threshold", f"< {summary['success_threshold_m']:g} m", "#2a9d3a"),
            ("threshold_to_3m", f"{summary['success_threshold_m']:g}–3 m", "#e9c46a"),
            ("3_to_10m", "3–10 m", "#f4a261"), ("above_10m", "> 10 m", "#c1440e")]

    def shares(m):
        s = summary["methods"][m]
        rate = s["estimation_rate"]
        return [100 * rate * s["repartition"][k] for k, _, _ in keys] + [100 * (1 - rate)]

    classes = keys + [("none", "no estimate", "#bbbbbb")]
    fig, ax = plt.subplots(figsize=(2.5 + 1.6 * len(methods), 3.8))
    xs = list(range(len(methods)))
    bottom = [0.0] * len(methods)
    for c, (key, label, color) in enumerate(classes):
        vals = [shares(m)[c] for m in methods]
        ax.bar(xs, vals, bottom=bottom, width=0.6, label=label, color=color)
        for x, b, v in zip(xs, bottom, vals):
            if v >= 6:
                ax.text(x, b + v / 2, f"{v:.1f} %", ha="center", va="center", fontsize=8)
        bottom = [b + v for b, v in zip(bottom, vals)]
    # The shares under each bar too: a 0.5 % slice is a line on the bar.
    ax.set_xticks(xs)
    ax.set_xticklabels([
        f"{m} ({summary['methods'][m]['runs']} runs)\n" + " / ".join(f"{v:.1f}" for v in shares(m)) + " %"
        for m in methods], fontsize=8)
    ax.set_ylim(0, 100)
    ax.set_ylabel("share of the runs (%)")
    ax.set_title("Where the runs end: error of the estimate, or none", fontsize=10)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "error_repartition.png"), dpi=110)
    plt.close(fig)
    return ["error_repartition.png"]


def save_deviation_figure(offsets, lines, title, name, out_dir, figsize=(6, 4), title_size=None):
    """Success-rate deviation (points) against the initial offset, one line
    per (label, deviations): Figure 11's axes, for terrain_deviation and
    nominal_deviation."""
    fig, ax = plt.subplots(figsize=figsize)
    for label, dev in lines:
        ax.plot(offsets, dev, "o-", label=label)
    ax.axhline(0, color="grey")
    ax.set_xlabel("initial position offset (m)")
    ax.set_ylabel("success-rate deviation (points)")
    ax.set_title(title, fontsize=title_size)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, name), dpi=110)
    plt.close(fig)
    return name


def figure_terrain_deviation(runs, thr, out_dir):
    """Figure 11: success-rate deviation from the overall rate vs initial offset, per terrain value."""
    files = []
    by_method = defaultdict(list)
    for r in runs:
        by_method[r["method"]].append(r)
    for method, rs in by_method.items():
        offsets = sorted({r["initial_offset_m"] for r in rs})
        terrain_values = sorted({t for r in rs for t in r["terrain"].split("|") if t})
        # A characteristic with one value in the campaign deviates by nothing:
        # drawn, its line would only hide the axis.
        values_of = defaultdict(set)
        for tv in terrain_values:
            values_of[tv.partition("=")[0]].add(tv)
        terrain_values = [tv for tv in terrain_values if len(values_of[tv.partition("=")[0]]) > 1]
        if len(offsets) < 2 or len(terrain_values) < 2:
            continue

        def rate(sel):
            est = [r for r in sel if r["estimated"]]
            return sum(r["error_xy_m"] <= thr for r in est) / len(est) if est else float("nan")

        lines = []
        for tv in terrain_values:
            dev = []
            for o in offsets:
                base = [r for r in rs if r["initial_offset_m"] == o]
                sel = [r for r in base if tv in r["terrain"].split("|")]
                dev.append(100 * (rate(sel) - rate(base)))
            # "scene.rocks.mean_distance_m=2.0" -> "mean_distance_m=2.0" (a split on
            # every "." would keep only the value's decimals).
            key, _, value = tv.partition("=")
            lines.append((key.split(".")[-1] + "=" + value, dev))
        files.append(save_deviation_figure(offsets, lines, f"{method.upper()}: deviation from all terrains",
                                           f"terrain_deviation_{method}.png", out_dir))
    return files


# The study grid is the campaign's three characteristics: a panel per value
# of the first, the second across, the third up (Table 1: relief; rock
# spacing x sun).
TABLE1_KEYS = ["scene.terrain.relief", "scene.rocks.mean_distance_m", "scene.sun.rover.elevation_deg"]
KEY_NAMES = {"scene.terrain.relief": ("relief", ""), "scene.rocks.mean_distance_m": ("rock spacing", "m"),
             "scene.sun.rover.elevation_deg": ("sun", "deg"), "scene.soil.albedo_variation": ("albedo variation", "")}


def key_name(key):
    name, unit = KEY_NAMES.get(key, (key.split(".")[-1], ""))
    return name, (f"{name} ({unit})" if unit else name)


def study_cells(runs, keys):
    """Per method, the runs of each cell (panel value, x, y) of the study grid
    of `keys`, when the campaign covers more than one cell."""
    if len(keys) != 3:
        return {}
    by_method = defaultdict(lambda: defaultdict(list))
    for r in runs:
        t = dict(kv.partition("=")[::2] for kv in r["terrain"].split("|") if kv)
        try:
            cell = (t[keys[0]], float(t[keys[1]]), float(t[keys[2]]))
        except (KeyError, ValueError):  # a characteristic not in the campaign, or "?" (not in a manifest)
            return {}
        by_method[r["method"]][cell].append(r)
    cells = {c for m in by_method.values() for c in m}
    return by_method if len(cells) > 1 else {}


def cell_rates(rs, thr):
    """(estimates, successes, runs) of a cell."""
    est = [r for r in rs if r["estimated"]]
    return len(est), sum(r["error_xy_m"] <= thr for r in est), len(rs)


def relief_order(reliefs):
    known = ["flat", "hilly", "cratered"]
    return sorted(reliefs, key=lambda x: (known.index(x) if x in known else len(known), x))


def panel_title(keys, value):
    return value if keys[0] == TABLE1_KEYS[0] else f"{key_name(keys[0])[0]} {value}"


def figure_study_heatmaps(runs, thr, keys, out_dir):
    """Heatmaps of the study grid, per localiser: estimation rate, success over
    the runs and success over the estimates on the second x third
    characteristic (Table 1: rock spacing x sun), one panel per value of the
    first (relief), with the counts in the cells."""
    files, md = [], []
    x_label, y_label = key_name(keys[1])[1], key_name(keys[2])[1]
    for method, cells in study_cells(runs, keys).items():
        reliefs = relief_order({c[0] for c in cells})
        spacings = sorted({c[1] for c in cells})
        suns = sorted({c[2] for c in cells})
        metrics = [("estimation rate", lambda e, s, n: (e, n)),
                   ("success, of the runs", lambda e, s, n: (s, n)),
                   ("success, of the estimates", lambda e, s, n: (s, e))]
        fig, axes = plt.subplots(len(metrics), len(reliefs), squeeze=False, layout="constrained",
                                 figsize=(1.6 + 1.1 * len(spacings) * len(reliefs), 1.0 + 0.85 * len(suns) * len(metrics)))
        image = None
        for row, (label, share) in enumerate(metrics):
            for col, relief in enumerate(reliefs):
                ax = axes[row][col]
                grid = [[float("nan")] * len(spacings) for _ in suns]
                for i, sun in enumerate(suns):
                    for j, sp in enumerate(spacings):
                        rs = cells.get((relief, sp, sun))
                        if not rs:
                            ax.text(j, i, "no runs", ha="center", va="center", fontsize=6, color="grey")
                            continue
                        num, den = share(*cell_rates(rs, thr))
                        if den:
                            grid[i][j] = 100 * num / den
                        ax.text(j, i, (f"{100 * num / den:.0f} %\n" if den else "–\n") + f"{num}/{den}",
                                ha="center", va="center", fontsize=7)
                image = ax.imshow(grid, cmap="RdYlGn", vmin=0, vmax=100, origin="lower", aspect="auto")
                ax.set_xticks(range(len(spacings)))
                ax.set_xticklabels([f"{x:g}" for x in spacings], fontsize=7)
                ax.set_yticks(range(len(suns)))
                ax.set_yticklabels([f"{x:g}" for x in suns], fontsize=7)
                if row == len(metrics) - 1:
                    ax.set_xlabel(x_label, fontsize=8)
                if col == 0:
                    ax.set_ylabel(y_label, fontsize=8)
                ax.set_title(f"{panel_title(keys, relief)}: {label}", fontsize=8)
        fig.colorbar(image, ax=axes, shrink=0.6, label="%")
        fig.suptitle(f"{method.upper()}: the study grid (success = error ≤ {thr:g} m)", fontsize=10)
        name = f"study_heatmaps_{method}.png"
        fig.savefig(os.path.join(out_dir, name), dpi=110)
        plt.close(fig)
        files.append(name)
        md += [f"### {method}: estimation / success over the runs, per cell", "",
               f"Rows: {y_label}; columns: {x_label}; success = error ≤ {thr:g} m.", ""]
        for relief in reliefs:
            md += [f"{panel_title(keys, relief)}:", "",
                   f"| {key_name(keys[2])[0]} \\ {key_name(keys[1])[0]} | " + " | ".join(f"{x:g}" for x in spacings) + " |",
                   "|---" * (len(spacings) + 1) + "|"]
            for sun in suns:
                line = []
                for sp in spacings:
                    rs = cells.get((relief, sp, sun))
                    if rs:
                        e, s, n = cell_rates(rs, thr)
                        line.append(f"{100 * e / n:.0f} % / {100 * s / n:.0f} %")
                    else:
                        line.append("–")
                md.append(f"| {sun:g} | " + " | ".join(line) + " |")
            md.append("")
    return files, md


def figure_nominal_deviation(runs, thr, keys, out_dir):
    """Figure 11 on a study grid: per localiser, the success rate (over the
    runs) of each cell that differs from the nominal cell in one factor,
    minus the nominal cell's, against the initial offset. The nominal cell
    is the first panel (Table 1: flat) at the middle values of the other two
    characteristics (4 m, sun 45 deg)."""
    files = []
    for method, cells in study_cells(runs, keys).items():
        spacings = sorted({c[1] for c in cells})
        suns = sorted({c[2] for c in cells})
        nominal = (relief_order({c[0] for c in cells})[0], spacings[len(spacings) // 2], suns[len(suns) // 2])
        if nominal not in cells:
            continue
        offsets = sorted({r["initial_offset_m"] for r in cells[nominal]})
        if len(offsets) < 2:
            continue

        def rate(rs, offset):
            sel = [r for r in rs if r["initial_offset_m"] == offset]
            return 100 * sum(r["estimated"] and r["error_xy_m"] <= thr for r in sel) / len(sel) if sel else float("nan")

        variants = []
        for axis in range(3):
            name, _ = key_name(keys[axis])
            for cell in sorted(cells, key=str):
                if cell[axis] != nominal[axis] and all(cell[k] == nominal[k] for k in range(3) if k != axis):
                    value = cell[axis] if axis == 0 else f"{cell[axis]:g}"
                    variants.append((f"{name} {value}", cell))
        if not variants:
            continue
        lines = [(label, [rate(cells[cell], o) - rate(cells[nominal], o) for o in offsets])
                 for label, cell in variants]
        title = (f"{method.upper()}: deviation from the nominal cell ({panel_title(keys, nominal[0])}, "
                 f"{key_name(keys[1])[0]} {nominal[1]:g}, {key_name(keys[2])[0]} {nominal[2]:g})")
        files.append(save_deviation_figure(offsets, lines, title, f"nominal_deviation_{method}.png", out_dir,
                                           figsize=(6.5, 4), title_size=9))
    return files


def figure_tpt_feature_noise(runs, out_dir):
    """Figure 6: TPT first-estimate error vs operator feature noise, for the
    estimates on three tie-points or more and on two (the paper's two cases;
    `inliers` is the tie-point count), mean with std bars."""
    rs = [r for r in runs if r["method"] == "tpt" and r["estimated"]]
    levels = sorted({r["feature_noise_px"] for r in rs})
    if len(levels) < 2:
        return []
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    # Each class a little aside (dx, in px) so that their bars do not overlap.
    step = min(b - a for a, b in zip(levels, levels[1:]))
    classes = [("≥ 3 tie-points", lambda n: n >= 3, "#c1440e", "o-", -0.06 * step),
               ("2 tie-points", lambda n: n == 2, "#1f5fa8", "s--", 0.06 * step)]
    for label, keep, color, style, dx in classes:
        xs, means, below, above, count = [], [], [], [], 0
        for lv in levels:
            e = [r["error_xy_m"] for r in rs if r["feature_noise_px"] == lv and keep(int(r["inliers"]))]
            if not e:
                continue
            mean = sum(e) / len(e)
            std = math.sqrt(sum((x - mean) ** 2 for x in e) / len(e))
            xs.append(lv + dx)
            means.append(mean)
            below.append(min(std, mean))  # an error is never negative
            above.append(std)
            count += len(e)
        if xs:
            ax.errorbar(xs, means, yerr=[below, above], fmt=style, color=color, capsize=3,
                        label=f"{label} ({count} estimates)")
    ax.set_ylim(bottom=0)
    ax.set_xlabel("visual feature error (px)")
    ax.set_ylabel("position error (m)")
    ax.set_title("TPT: first estimate error vs visual feature error", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "tpt_feature_noise.png"), dpi=110)
    plt.close(fig)
    return ["tpt_feature_noise.png"]


def figure_trajectory_end(runs, out_dir):
    """Figure 7's question: TPT's error at the end of each sub-segment against the
    run's own dead reckoning, both in % of the distance driven (TPT covers its
    sub-segment; CM and DICOR stop at their first estimate)."""
    rs = [r for r in runs if r["method"] == "tpt" and int(r["last_frame"]) > int(r["first_frame"])
          and float(r["segment_length_m"]) > 0 and not math.isnan(r["final_error_xy_m"])]
    if len(rs) < 2:
        return [], []
    length = [float(r["segment_length_m"]) for r in rs]
    dr = [100 * r["final_dr_error_xy_m"] / d for r, d in zip(rs, length)]
    tpt = [100 * r["final_error_xy_m"] / d for r, d in zip(rs, length)]
    band = [i for i, x in enumerate(dr) if 2 <= x <= 9]
    below = sum(tpt[i] < dr[i] for i in band)
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    ax.axvspan(2, 9, color="#dddddd", label="dead reckoning 2–9 %")
    # Log axes: the errors span three decades; an exact 0 is drawn at the floor.
    floor = 0.01
    ax.scatter([max(x, floor) for x in dr], [max(y, floor) for y in tpt], s=8, color="#c1440e", label="runs")
    lo = max(floor, min(min(dr), min(tpt)) / 1.5)
    hi = max(max(dr), max(tpt)) * 1.5
    ax.plot([lo, hi], [lo, hi], color="black", lw=0.8, label="TPT = dead reckoning")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(lo, hi)
    ax.set_ylim(lo, hi)
    ax.set_xlabel("dead reckoning at the end (% of the distance)")
    ax.set_ylabel("TPT at the end (% of the distance)")
    ax.set_title(f"TPT vs dead reckoning: below in {below} of {len(band)} runs (2–9 %)", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "tpt_trajectory_end.png"), dpi=110)
    plt.close(fig)
    mean = lambda v: sum(v) / len(v) if v else float("nan")
    md = ["### tpt: end of the trajectory against dead reckoning", "",
          "| runs | below dead reckoning | TPT, % of the distance | dead reckoning, % |", "|---|---|---|---|",
          f"| all {len(rs)} | {sum(t < d for t, d in zip(tpt, dr))} | {mean(tpt):.2f} | {mean(dr):.2f} |",
          f"| dead reckoning 2–9 %: {len(band)} | {below} | {mean([tpt[i] for i in band]):.2f} | "
          f"{mean([dr[i] for i in band]):.2f} |", ""]
    return ["tpt_trajectory_end.png"], md


def figure_tpt_drift(runs, thr, out_dir):
    """Figure 7: TPT in tracking, against the same runs without it (dead
    reckoning): success at the end of the sub-segment vs the input's drift
    in % of the distance, and the end error vs the distance driven, with the
    distance after which TPT's mean end error passes the threshold."""
    rs = [r for r in runs if r["method"] == "tpt" and float(r["segment_length_m"]) > 0
          and not math.isnan(r["final_dr_error_xy_m"])]
    if len(rs) < 20:
        return []
    length = [float(r["segment_length_m"]) for r in rs]
    drift = [100 * r["final_dr_error_xy_m"] / d for r, d in zip(rs, length)]
    # A run without any TPT estimate ends on dead reckoning.
    tpt_end = [r["final_dr_error_xy_m"] if math.isnan(r["final_error_xy_m"]) else r["final_error_xy_m"] for r in rs]

    def bins(values, n):
        lo, hi = min(values), max(values)
        if hi <= lo:
            return []
        edges = [lo + (hi - lo) * k / n for k in range(n + 1)]
        out = []
        for a, b in zip(edges, edges[1:]):
            idx = [i for i, v in enumerate(values) if a <= v < b or (b == hi and v == hi)]
            if len(idx) >= 5:
                out.append(((a + b) / 2, idx))
        return out

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    by_drift = bins(drift, 8)
    for label, errors, style, color in (("with TPT", tpt_end, "o-", "#c1440e"),
                                        ("dead reckoning alone", [r["final_dr_error_xy_m"] for r in rs], "s--", "grey")):
        ax1.plot([c for c, _ in by_drift], [100 * sum(errors[i] <= thr for i in idx) / len(idx) for _, idx in by_drift],
                 style, color=color, label=label)
    ax1.set_xlabel("input drift at the end (% of the distance)")
    ax1.set_ylabel(f"success at the end (error ≤ {thr:g} m, %)")
    ax1.set_ylim(0, 105)
    ax1.legend(fontsize=8)
    by_length = bins(length, 8)
    mean = lambda v: sum(v) / len(v)
    tpt_curve = [(c, mean([tpt_end[i] for i in idx])) for c, idx in by_length]
    ax2.plot([c for c, _ in tpt_curve], [e for _, e in tpt_curve], "o-", color="#c1440e", label="with TPT")
    ax2.plot([c for c, _ in by_length], [mean([rs[i]["final_dr_error_xy_m"] for i in idx]) for _, idx in by_length],
             "s--", color="grey", label="dead reckoning alone")
    ax2.axhline(thr, color="grey", ls=":", lw=1, zorder=0)
    past = [c for c, e in tpt_curve if e > thr]
    title = (f"TPT's mean end error passes {thr:g} m near {past[0]:.0f} m" if past
             else f"TPT's mean end error stays ≤ {thr:g} m to {by_length[-1][0]:.0f} m" if by_length else "")
    ax2.set_title(title, fontsize=9)
    ax2.set_xlabel("distance driven (m)")
    ax2.set_ylabel("mean error at the end (m)")
    ax2.set_ylim(bottom=0)
    ax2.legend(fontsize=8)
    fig.suptitle(f"TPT in tracking: {len(rs)} runs", fontsize=10)
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "tpt_drift.png"), dpi=110)
    plt.close(fig)
    return ["tpt_drift.png"]


def main():
    if len(sys.argv) != 2:
        fail("usage: report.py CAMPAIGN_DIR")
    out_dir = sys.argv[1]
    runs = read_runs(os.path.join(out_dir, "runs.csv"))
    spath = os.path.join(out_dir, "summary.json")
    if not os.path.isfile(spath):
        fail(f"{spath}: file not found (the campaign did not finish; resume it with --resume)")
    with open(spath) as f:
        summary = json.load(f)
    thr = summary["success_threshold_m"]
    md = [f"# Campaign report: {os.path.abspath(out_dir)}", "",
          f"{summary['runs']} runs; success = error ≤ {thr} m, counted over the estimates and over the runs "
          "(the paper's rate: a run with no estimate is no success); estimation rate over the runs.", ""]
    md += metrics_table("Per localiser", [(m, v) for m, v in summary["methods"].items()])
    for method, m in summary["methods"].items():
        md += metrics_table(f"{method}: per noise configuration",
                            [(noise_label(g["noise"]), g) for g in m["per_noise"]])
        md += metrics_table(f"{method}: per terrain characteristic", list(m["per_terrain"].items()))
        if len(m.get("per_dataset", {})) > 1:
            md += metrics_table(f"{method}: per dataset",
                                [(os.path.basename(d.rstrip("/")) or d, g) for d, g in m["per_dataset"].items()])
    cpath = os.path.join(out_dir, "config.json")
    keys = TABLE1_KEYS
    if os.path.isfile(cpath):
        with open(cpath) as f:
            keys = json.load(f).get("characteristics", TABLE1_KEYS)
    study_figures, study_md = figure_study_heatmaps(runs, thr, keys, out_dir)
    md += study_md
    trajectory_figures, trajectory_md = figure_trajectory_end(runs, out_dir)
    md += trajectory_md
    figures = (figure_error_vs_noise(summary, out_dir) + figure_repartition(summary, out_dir)
               + figure_terrain_deviation(runs, thr, out_dir) + figure_tpt_feature_noise(runs, out_dir)
               + study_figures + figure_nominal_deviation(runs, thr, keys, out_dir) + trajectory_figures + figure_tpt_drift(runs, thr, out_dir))
    md += ["## Figures", ""] + [f"![{f}]({f})" for f in figures]
    with open(os.path.join(out_dir, "summary.md"), "w") as f:
        f.write("\n".join(md) + "\n")
    print(f"report: {os.path.join(out_dir, 'summary.md')} and {len(figures)} figure(s)")


if __name__ == "__main__":
    main()

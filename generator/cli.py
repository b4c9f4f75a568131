#!/usr/bin/python3
"""ALPER dataset generator command line (pure Python; starts Blender for rendering).

    cli.py generate --scene S.json --out DIR [--seed N] [--frames A:B] [--samples N]
    cli.py datasets build [--set NAME] [--jobs N] [--root DIR]
    cli.py datasets list
    cli.py bench [--repeat N]
    cli.py spec-doc            (prints the key table of docs/scene-spec.md)

Exit status 0 on success; otherwise one line "alper generate: error: ..." on stderr.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import deque
from typing import List, Optional

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, HERE)

from alper_gen import spec as spec_mod  # noqa: E402

MIN_BLENDER = (3, 4)
INSTALL_HINT = "install it with `apt-get install blender` (Blender >= 3.4 is needed), or set ALPER_BLENDER to its path"


class CliError(Exception):
    pass


def find_blender() -> str:
    exe = os.environ.get("ALPER_BLENDER") or shutil.which("blender")
    if not exe or not os.path.exists(exe):
        raise CliError("Blender not found: " + INSTALL_HINT)
    try:
        out = subprocess.run([exe, "-b", "--factory-startup", "--version"], capture_output=True, text=True, timeout=60).stdout
    except (OSError, subprocess.SubprocessError) as e:
        raise CliError("Blender at %s does not run (%s): %s" % (exe, e, INSTALL_HINT))
    m = re.search(r"Blender (\d+)\.(\d+)", out)
    if not m:
        raise CliError("cannot read the version of Blender at %s: %s" % (exe, INSTALL_HINT))
    ver = (int(m.group(1)), int(m.group(2)))
    if ver < MIN_BLENDER:
        raise CliError("Blender %d.%d at %s is too old: %s" % (ver[0], ver[1], exe, INSTALL_HINT))
    return exe


def parse_frames(text: Optional[str]):
    if text is None:
        return None
    m = re.fullmatch(r"\s*(\d+)\s*:\s*(\d+)\s*", text)
    if not m or int(m.group(1)) >= int(m.group(2)):
        raise CliError("--frames: expected A:B with integers 0 <= A < B, got %r" % text)
    return int(m.group(1)), int(m.group(2))


def resolve(scene: str, seed=None, frames=None, samples=None):
    spec = spec_mod.apply_samples(spec_mod.load(scene, seed=seed, frames=frames), samples)
    # pre-flight of everything that does not need Blender: trajectory inside the terrain, frames range
    from alper_gen import pipeline
    pipeline.Plan(spec)
    return spec


def _die_with_parent() -> None:
    """In a child between fork and exec: SIGTERM when this process dies
    (Linux prctl PR_SET_PDEATHSIG), so that Blender never outlives alper."""
    import ctypes
    ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG = 1


def _terminate(p: subprocess.Popen) -> None:
    if p.poll() is None:
        p.terminate()
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def run_blender(args: List[str], prefix: str = "") -> None:
    """Run blender_main.py in Blender; print its progress lines, raise CliError with its error line."""
    exe = find_blender()
    # The renders' temporary folder is this process's: removed here however
    # Blender ends (on SIGTERM Blender exits without unwinding its Python).
    tmp = tempfile.mkdtemp(prefix="alper_render_")
    cmd = [exe, "-b", "--factory-startup", "--python-exit-code", "1", "-P", os.path.join(HERE, "blender_main.py"),
           "--"] + args + ["--tmp", tmp]
    env = dict(os.environ)
    tail: deque = deque(maxlen=40)
    errors: List[str] = []
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1, env=env,
                         preexec_fn=_die_with_parent)
    assert p.stdout is not None
    try:
        for line in p.stdout:
            line = line.rstrip("\n")
            if line.startswith("ALPER: "):
                print(prefix + line[7:], flush=True)
                continue
            tail.append(line)
            if re.match(r"^\s*(\w*Error|ERROR)\b:?", line):
                errors.append(line.strip())
        rc = p.wait()
    finally:
        _terminate(p)  # interrupted: Blender goes too
        shutil.rmtree(tmp, ignore_errors=True)
    if rc != 0:
        if os.environ.get("ALPER_VERBOSE"):
            sys.stderr.write("\n".join(tail) + "\n")
        errors = [e for e in errors if "script failed, file:" not in e]
        msg = errors[-1] if errors else (tail[-1] if tail else "no output")
        raise CliError("Blender failed (exit %d): %s" % (rc, msg))


# What a dataset folder holds at its top level, also before its manifest is
# first written (an interrupted run).
DATASET_ENTRIES = {"manifest.json", "orbital", "rover", "derived"}


def check_out_folder(out: str) -> None:
    """Refuse an --out that is a file, or a folder holding anything but an
    ALPER dataset: generate writes and replaces files by their names there."""
    if os.path.lexists(out) and not os.path.isdir(out):
        raise CliError("--out %s is a file, not a folder: choose a new or empty folder" % out)
    if not os.path.isdir(out):
        return
    entries = sorted(os.listdir(out))
    if "manifest.json" in entries:
        return  # a dataset: the generator removes and replaces only the files its manifest lists
    foreign = [e for e in entries if e not in DATASET_ENTRIES]
    if foreign:
        shown = ", ".join(foreign[:5]) + (", ..." if len(foreign) > 5 else "")
        raise CliError("--out %s is not empty and holds no ALPER dataset (%s): choose a new or empty folder; "
                       "nothing was written" % (out, shown))


def cmd_generate(a) -> None:
    frames = parse_frames(a.frames)
    spec = resolve(a.scene, a.seed, frames, a.samples)
    check_out_folder(a.out)
    os.makedirs(a.out, exist_ok=True)
    args = ["--scene", os.path.abspath(a.scene), "--out", os.path.abspath(a.out)]
    if a.seed is not None:
        args += ["--seed", str(a.seed)]
    if frames:
        args += ["--frames", "%d:%d" % frames]
    if a.samples is not None:
        args += ["--samples", str(a.samples)]
    t0 = time.time()
    run_blender(args)
    print("%s: dataset %s written in %.1f s" % (spec["name"], a.out, time.time() - t0), flush=True)


# -- sets ---------------------------------------------------------------------

SETS_DIR = os.path.join(REPO, "scenes", "sets")


def load_set(name: str) -> List[str]:
    p = os.path.join(SETS_DIR, name + ".json")
    if not os.path.isfile(p):
        avail = sorted(f[:-5] for f in os.listdir(SETS_DIR) if f.endswith(".json")) if os.path.isdir(SETS_DIR) else []
        raise CliError("--set: unknown set %r (available: %s)" % (name, ", ".join(avail)))
    with open(p) as f:
        data = json.load(f)
    return [os.path.normpath(os.path.join(REPO, "scenes", s)) for s in data["scenes"]]


def is_complete(out: str, spec) -> bool:
    p = os.path.join(out, "manifest.json")
    try:
        with open(p) as f:
            m = json.load(f)
    except (OSError, json.JSONDecodeError):
        return False
    from alper_gen import pipeline
    return m.get("complete") is True and pipeline.same_scene(m, spec) is None


def plan_set(name: str, root: str):
    """(scene path, output folder, dataset name, complete) for each scene of a set."""
    out = []
    for s in load_set(name):
        spec = resolve(s)
        d = os.path.join(root, spec["name"])
        out.append((s, d, spec["name"], is_complete(d, spec)))
    return out


def cmd_datasets(a) -> None:
    if a.action == "plan":
        # For `alper slurm datasets`: the set's datasets and which are complete, as JSON.
        root = os.path.abspath(a.root or os.path.join(REPO, "datasets"))
        items = [{"scene": s, "out": d, "name": n, "complete": c} for s, d, n, c in plan_set(a.set, root)]
        print(json.dumps({"set": a.set, "root": root, "datasets": items}, indent=1))
        return
    if a.action == "list":
        for f in sorted(os.listdir(SETS_DIR)):
            if f.endswith(".json"):
                print("%-10s %d scenes" % (f[:-5], len(load_set(f[:-5]))))
        return
    root = os.path.abspath(a.root or os.path.join(REPO, "datasets"))
    os.makedirs(root, exist_ok=True)
    scenes = []
    todo = []
    for s, out, name, complete in plan_set(a.set, root):
        scenes.append(s)
        if complete:
            print("%s: complete, skipped" % name, flush=True)
        else:
            todo.append((s, out, name))
    print("set %s: %d scenes, %d to generate into %s (jobs %d)" % (a.set, len(scenes), len(todo), root, a.jobs), flush=True)
    failures = []
    running: List = []
    queue = list(todo)
    cores = os.cpu_count() or 1
    threads = max(1, cores // max(1, a.jobs))
    try:
        while queue or running:
            while queue and len(running) < a.jobs:
                s, out, name = queue.pop(0)
                cmd = [sys.executable, os.path.abspath(__file__), "generate", "--scene", s, "--out", out]
                env = dict(os.environ)
                if a.jobs > 1:
                    env["ALPER_THREADS"] = str(threads)
                running.append((subprocess.Popen(cmd, env=env, preexec_fn=_die_with_parent), name))
            time.sleep(0.5)
            for item in list(running):
                p, name = item
                if p.poll() is not None:
                    running.remove(item)
                    if p.returncode != 0:
                        failures.append(name)
    finally:
        for p, _ in running:  # interrupted: the generators go too
            _terminate(p)
    if failures:
        raise CliError("%d of %d datasets failed: %s" % (len(failures), len(todo), ", ".join(failures)))
    print("set %s: all %d datasets complete" % (a.set, len(scenes)), flush=True)


# -- bench ---------------------------------------------------------------------

def cmd_bench(a) -> None:
    scene = os.path.join(REPO, "scenes", "bench.json")
    spec = resolve(scene)
    results = []
    for r in range(a.repeat):
        out = tempfile.mkdtemp(prefix="alper_bench_")
        try:
            t0 = time.time()
            run_blender(["--scene", scene, "--out", out], prefix="  ")
            wall = time.time() - t0
            with open(os.path.join(out, "manifest.json")) as f:
                m = json.load(f)
        finally:
            shutil.rmtree(out, ignore_errors=True)
        tm = m["timings"]
        results.append((tm, wall, m))
    n = results[0][2]["frame_count"]
    print("bench: scene %s, %dx%d stereo, %d samples, %d frames, %d terrain vertices" % (
        spec["name"], spec["camera"]["width"], spec["camera"]["height"], spec["render"]["samples"], n,
        results[0][2]["stats"]["mesh"]["vertices"]))
    keys = ["plan_s", "scene_build_s", "ortho_render_s", "frame_first_s", "frame_mean_s", "total_s",
            "plan_cpu_s", "scene_build_cpu_s", "ortho_render_cpu_s", "frame_first_cpu_s", "frame_mean_cpu_s"]
    for k in keys:
        vals = [tm.get(k, float("nan")) for tm, _, _ in results]
        print("  %-18s %s" % (k, "  ".join("%.2f" % v for v in vals)))
    best = min(results, key=lambda r: r[0]["frame_mean_s"])[0]
    cores = os.cpu_count() or 1
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("nan")
    build = best["plan_s"] + best["scene_build_s"]
    build_cpu = best["plan_cpu_s"] + best["scene_build_cpu_s"]
    pair_idle = best["frame_mean_cpu_s"] / cores
    print("machine: %d cores, load average %.1f at the end (other jobs inflate wall times; the CPU-time figures do not)" % (cores, load))
    print("scene build (plan + numpy mesh + bpy): wall %.1f s, CPU %.1f s  (target <= 15 s)" % (build, build_cpu))
    print("seconds per %dx%d stereo pair (both views + GT depth): wall %.2f s, CPU %.2f s -> %.2f s on %d idle cores  (target <= 2 s)" % (
        spec["camera"]["width"], spec["camera"]["height"], best["frame_mean_s"], best["frame_mean_cpu_s"], pair_idle, cores))
    est = build_cpu + best.get("ortho_render_cpu_s", 0) / cores + best["frame_first_cpu_s"] / cores + 132 * pair_idle
    print("40 m continuous traverse (133 pairs) on an idle machine, from CPU times: %.0f s  (target <= 300 s)" % est)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="alper", description="ALPER Blender dataset generator")
    sub = ap.add_subparsers(dest="cmd", required=True)
    g = sub.add_parser("generate", help="render one dataset")
    g.add_argument("--scene", required=True, help="scene spec JSON (docs/scene-spec.md)")
    g.add_argument("--out", required=True,
                   help="dataset folder: new, empty, or an earlier render of the same scene (resumed, or skipped if complete)")
    g.add_argument("--seed", type=int, help="overrides the scene's seed")
    g.add_argument("--frames", help="A:B, keep acquisitions A to B-1 only, renumbered from 0")
    g.add_argument("--samples", type=int, help="overrides render.samples (Cycles samples per pixel)")
    d = sub.add_parser("datasets", help="generate a study set")
    d.add_argument("action", choices=["build", "list", "plan"],
                   help="build: render the set's missing datasets; list: the sets; plan: JSON of which are complete")
    d.add_argument("--set", default="default", help="a set of scenes/sets/ (default: default)")
    d.add_argument("--jobs", type=int, default=1, help="datasets rendered at once (default 1)")
    d.add_argument("--root", help="datasets folder (default: datasets/ of the repository)")
    b = sub.add_parser("bench", help="time scene build and stereo pairs")
    b.add_argument("--repeat", type=int, default=1, help="times the bench is run (default 1)")
    sub.add_parser("spec-doc", help="print the scene-spec key table (markdown)")
    c = sub.add_parser("check", help="validate a dataset (Python-side twin of `alper check`)")
    c.add_argument("dir")
    a = ap.parse_args(argv)
    try:
        if a.cmd == "generate":
            cmd_generate(a)
        elif a.cmd == "datasets":
            if a.jobs < 1:
                raise CliError("--jobs: expected an integer >= 1, got %d" % a.jobs)
            cmd_datasets(a)
        elif a.cmd == "bench":
            cmd_bench(a)
        elif a.cmd == "check":
            from alper_gen.check import check
            errs = check(a.dir)
            for e in errs:
                print(e)
            if errs:
                raise CliError("%d problem(s) in %s" % (len(errs), a.dir))
            print("%s: ok" % a.dir)
        elif a.cmd == "spec-doc":
            sys.stdout.write(spec_mod.markdown_table())
    except (CliError, spec_mod.SpecError) as e:
        sys.stderr.write("alper %s: error: %s\n" % (a.cmd, e))
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("alper %s: interrupted\n" % a.cmd)
        return 130
    return 0


def _interrupt(signum, frame):
    raise KeyboardInterrupt


if __name__ == "__main__":
    signal.signal(signal.SIGTERM, _interrupt)  # as Ctrl-C: children stopped, temporary folders removed
    sys.exit(main())

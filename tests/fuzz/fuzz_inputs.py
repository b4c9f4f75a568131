#!/usr/bin/env python3
"""Hostile inputs: every file of the tiny dataset, scene specs and campaign
configs, mutated (truncated, bytes flipped, extreme numbers, wrong types,
missing keys, hostile paths) and fed to the real tools. Each input must give
a valid result or a named error: no crash, no sanitizer report, no hang.

    fuzz_inputs.py --alper BUILD/apps/alper --tiny BUILD/test-data/tiny --work DIR
                   [--count N] [--seed S] [--timeout SECONDS]

Deterministic: the same seed gives the same inputs. Prints one line per
failing input and a summary; exits 1 when any input failed.
"""
import argparse
import hashlib
import json
import os
import random
import re
import shutil
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
CLI = os.path.join(ROOT, "generator", "cli.py")

EXTREMES = ["1e308", "-1e308", "nan", "inf", "-inf", "1e-320", "4294967296", "-1", "0", "2147483648",
            "-9223372036854775809", "0x10", "1e30", "\"text\"", "null", "[]", "{}", "true"]
HOSTILE_PATHS = ["../../etc/passwd", "/etc/passwd", "..", "", "a\u00e9\u4e2d/\u00fc", "x" * 300, "nul\\0l"]
# A crash, an uncaught exception or a sanitizer report: never a named error.
BAD_OUTPUT = re.compile(r"AddressSanitizer|runtime error:|LeakSanitizer|terminate called|Segmentation fault|"
                        r"Aborted|Traceback \(most recent call last\)|std::bad_alloc|core dumped")


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 16), b""):
            h.update(chunk)
    return h.hexdigest()


def mutate_text(text, rng):
    """One text mutation: a number made extreme, a token retyped, a line or
    key dropped, a truncation or a flipped character."""
    kind = rng.choice(["number", "number", "number", "line", "truncate", "flip", "json"])
    if kind == "json":
        try:
            doc = json.loads(text)
        except ValueError:
            kind = "number"
        else:
            mutate_json(doc, rng)
            return "json", json.dumps(doc)
    if kind == "number":
        spans = [m.span() for m in re.finditer(r"-?\d+(\.\d+)?([eE][-+]?\d+)?", text)]
        if spans:
            a, b = rng.choice(spans)
            return "number", text[:a] + rng.choice(EXTREMES) + text[b:]
        kind = "truncate"
    if kind == "line":
        lines = text.splitlines(True)
        if len(lines) > 1:
            del lines[rng.randrange(len(lines))]
            return "line", "".join(lines)
        kind = "truncate"
    if kind == "truncate":
        return "truncate", text[:rng.randrange(max(1, len(text)))]
    i = rng.randrange(max(1, len(text)))
    return "flip", text[:i] + chr(rng.choice([0, 9, 34, 44, 0x7f, 0xe9, 0x2028])) + text[i + 1:]


def mutate_json(doc, rng):
    """Changes one value of a JSON document in place: deleted, retyped,
    extreme or a hostile path."""
    path = []
    node = doc
    while isinstance(node, (dict, list)) and node and rng.random() < 0.7:
        key = rng.choice(list(node.keys())) if isinstance(node, dict) else rng.randrange(len(node))
        path.append((node, key))
        node = node[key]
    if not path:
        if isinstance(doc, dict):
            doc["unknown_key"] = 1
        return
    parent, key = path[-1]
    choice = rng.random()
    if choice < 0.2 and isinstance(parent, dict):
        del parent[key]
    elif choice < 0.45:
        parent[key] = json.loads(rng.choice(["1e308", "-1e308", "-1", "0", "4294967296", "1e30", "null",
                                             "\"text\"", "[]", "{}", "true", "-9223372036854775809"]))
    elif choice < 0.6:
        parent[key] = rng.choice(HOSTILE_PATHS)
    elif choice < 0.8:
        parent[key] = [parent[key]] * rng.choice([0, 2, 1000])
    else:
        parent[key] = float("nan") if rng.random() < 0.5 else float("inf")


def mutate_binary(data, rng):
    kind = rng.choice(["truncate", "flip", "zero", "header"])
    if kind == "truncate" or not data:
        return "truncate", data[:rng.randrange(max(1, len(data)))]
    b = bytearray(data)
    if kind == "flip":
        for _ in range(rng.choice([1, 4, 64])):
            i = rng.randrange(len(b))
            b[i] ^= 1 << rng.randrange(8)
    elif kind == "zero":
        i = rng.randrange(len(b))
        n = rng.choice([16, 256, 4096])
        b[i:i + n] = bytes(len(b[i:i + n]))
    else:  # the header, where sizes and types live
        for _ in range(4):
            i = rng.randrange(min(len(b), 64))
            b[i] = rng.randrange(256)
    return kind, bytes(b)


class Runner:
    def __init__(self, timeout):
        self.timeout = timeout
        self.failures = []
        self.counts = {"inputs": 0, "ok": 0, "named_error": 0, "names_file": 0}

    def run(self, label, cmd, mutated_name=None, env=None):
        """Runs cmd on one hostile input; records it. Returns the exit code."""
        self.counts["inputs"] += 1
        e = dict(os.environ)
        e.update(env or {})
        t0 = time.time()
        try:
            p = subprocess.run(cmd, capture_output=True, text=True, errors="replace", timeout=self.timeout, env=e)
        except subprocess.TimeoutExpired:
            self.failures.append("%s: hang (> %.0f s): %s" % (label, self.timeout, " ".join(cmd)))
            return None
        out = p.stdout + p.stderr
        if p.returncode < 0 or p.returncode > 2 or BAD_OUTPUT.search(out):
            first = BAD_OUTPUT.search(out)
            what = first.group(0) if first else "exit %d" % p.returncode
            tail = [l for l in p.stderr.strip().splitlines() if l.strip()][-3:]
            self.failures.append("%s: %s in %.1f s: %s | %s" % (label, what, time.time() - t0, " ".join(cmd),
                                                               " / ".join(tail)))
        elif p.returncode == 0:
            self.counts["ok"] += 1
        elif not out.strip():
            self.failures.append("%s: exit %d without a message: %s" % (label, p.returncode, " ".join(cmd)))
        else:
            self.counts["named_error"] += 1
            if mutated_name and os.path.basename(mutated_name) in out:
                self.counts["names_file"] += 1
        return p.returncode


def dataset_cases(args, rng, runner, count):
    files = []
    for d, _, names in os.walk(args.tiny):
        rel_d = os.path.relpath(d, args.tiny)
        if rel_d.split(os.sep)[0] == "derived":
            continue
        files += [os.path.normpath(os.path.join(rel_d, n)) for n in names]
    files.sort()
    case = os.path.join(args.work, "dataset")
    deep = 0  # stereo and localisers too, on the inputs check accepts (at most 40)
    for i in range(count):
        shutil.rmtree(case, ignore_errors=True)
        shutil.copytree(args.tiny, case, ignore=shutil.ignore_patterns("derived"))
        rel = files[i % len(files)] if i < len(files) else rng.choice(files)
        path = os.path.join(case, rel)
        with open(path, "rb") as f:
            data = f.read()
        if rel.endswith((".json", ".csv")):
            kind, text = mutate_text(data.decode("utf-8", "replace"), rng)
            data = text.encode("utf-8", "surrogatepass")
        else:
            kind, data = mutate_binary(data, rng)
        with open(path, "wb") as f:
            f.write(data)
        if rel != "manifest.json":  # keep the hashes right: the parsers, not the checksum, see the input
            mpath = os.path.join(case, "manifest.json")
            with open(mpath) as f:
                man = json.load(f)
            if rel in man.get("files", {}):
                man["files"][rel] = {"sha256": sha256(path), "bytes": len(data)}
                with open(mpath, "w") as f:
                    json.dump(man, f)
        label = "dataset %d %s (%s)" % (i, rel, kind)
        rc = runner.run(label, [args.alper, "check", case], rel)
        if rc == 0 and deep < 40:
            deep += 1
            out = os.path.join(args.work, "localize")
            shutil.rmtree(out, ignore_errors=True)
            if runner.run(label + " stereo", [args.alper, "stereo", case], rel) == 0:
                runner.run(label + " localize",
                           [args.alper, "localize", "--method", "dr,dicor,cm", case, "--out", out], rel)


def scene_cases(args, rng, runner, count):
    scenes = [os.path.join(ROOT, "scenes", "tiny.json"), os.path.join(ROOT, "scenes", "default.json")]
    for i in range(count):
        src = scenes[i % len(scenes)]
        with open(src) as f:
            text = f.read()
        kind, text = mutate_text(text, rng)
        path = os.path.join(args.work, "scene_%d.json" % i)
        with open(path, "w", encoding="utf-8", errors="surrogatepass") as f:
            f.write(text)
        out = os.path.join(args.work, "scene_out")
        shutil.rmtree(out, ignore_errors=True)
        # No Blender: a valid spec ends at "Blender not found", a bad one before.
        runner.run("scene %d %s (%s)" % (i, os.path.basename(src), kind),
                   [sys.executable, CLI, "generate", "--scene", path, "--out", out], os.path.basename(path),
                   env={"ALPER_BLENDER": "/nonexistent/blender"})


def campaign_cases(args, rng, runner, count):
    data = os.path.join(args.work, "campaign_data", "tiny")
    if not os.path.isdir(data):
        shutil.copytree(args.tiny, data)
    base = {"description": "fuzz", "datasets": ["tiny"], "methods": ["dr", "dicor"],
            "noise": [{"initial_offset_m": 2, "initial_heading_deg": 2, "step_error_m": 0.02}],
            "runs_per_config": 2, "segment_length_m": [1, 2], "seed": 5,
            "datasets_root": os.path.dirname(data)}
    for i in range(count):
        doc = json.loads(json.dumps(base))
        mutate_json(doc, rng)
        if rng.random() < 0.3:
            mutate_json(doc, rng)
        path = os.path.join(args.work, "campaign_%d.json" % i)
        with open(path, "w") as f:
            json.dump(doc, f)
        out = os.path.join(args.work, "campaign_out")
        shutil.rmtree(out, ignore_errors=True)
        runner.run("campaign %d" % i, [args.alper, "campaign", "--config", path, "--out", out, "--threads", "1"],
                   os.path.basename(path))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--alper", required=True)
    ap.add_argument("--tiny", required=True, help="a complete tiny dataset (scenes/tiny.json)")
    ap.add_argument("--work", required=True, help="scratch folder (emptied)")
    ap.add_argument("--count", type=int, default=500, help="inputs in all (60 % dataset, 20 % scene, 20 % campaign)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--timeout", type=float, default=60.0, help="seconds per tool run")
    args = ap.parse_args()
    if not os.path.isfile(os.path.join(args.tiny, "manifest.json")):
        sys.exit("fuzz_inputs: %s is not a dataset (no manifest.json)" % args.tiny)
    shutil.rmtree(args.work, ignore_errors=True)
    os.makedirs(args.work)
    rng = random.Random(args.seed)
    runner = Runner(args.timeout)
    t0 = time.time()
    n_data = args.count * 6 // 10
    n_scene = args.count * 2 // 10
    dataset_cases(args, rng, runner, n_data)
    scene_cases(args, rng, runner, n_scene)
    campaign_cases(args, rng, runner, args.count - n_data - n_scene)
    for f in runner.failures:
        print("FAIL " + f)
    c = runner.counts
    print("fuzz_inputs: %d tool runs on %d inputs in %.0f s: %d valid, %d named errors (%d naming the mutated "
          "file), %d failures" % (c["inputs"], args.count, time.time() - t0, c["ok"], c["named_error"],
                                   c["names_file"], len(runner.failures)))
    return 1 if runner.failures else 0


if __name__ == "__main__":
    sys.exit(main())

"""Generator tests with real Blender on tiny scenes (python3 -m unittest; each test runs cli.py).

Datasets go to $ALPER_TEST_TMP (default: a fresh temporary folder).
"""
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(REPO, "generator"))

from alper_gen import camera, exr, images  # noqa: E402
from alper_gen.check import check  # noqa: E402

CLI = os.path.join(REPO, "generator", "cli.py")
SCENES = os.path.join(REPO, "tests", "generator", "scenes")
ALPER = os.path.join(REPO, "build", "apps", "alper")
TMP = os.environ.get("ALPER_TEST_TMP") or tempfile.mkdtemp(prefix="alper_gen_test_")
os.makedirs(TMP, exist_ok=True)


def run_cli(*args, env=None):
    e = dict(os.environ)
    e.update(env or {})
    return subprocess.run([sys.executable, CLI] + list(args), capture_output=True, text=True, env=e)


def generate(scene, name, *extra):
    out = os.path.join(TMP, name)
    r = run_cli("generate", "--scene", scene, "--out", out, *extra)
    if r.returncode != 0:
        raise AssertionError("generate %s failed:\n%s\n%s" % (scene, r.stdout[-3000:], r.stderr[-3000:]))
    return out, r


def read_csv(path):
    with open(path) as f:
        lines = [l.strip().split(",") for l in f if l.strip()]
    return lines[0], np.array([[float(c) for c in l] for l in lines[1:]]).reshape(-1, len(lines[0]))


def world_from_camera(root, frame):
    with open(os.path.join(root, "rover", "calib.json")) as f:
        cal = json.load(f)
    _, poses = read_csv(os.path.join(root, "rover", "poses.csv"))
    p = poses[frame]
    wr = np.eye(4)
    wr[:3, :3] = camera.matrix_from_quat(p[5:9])
    wr[:3, 3] = p[2:5]
    ptu = [e for e in cal["ptu"] if abs(e["pan_deg"] - p[9]) < 1e-6 and abs(e["tilt_deg"] - p[10]) < 1e-6][0]
    return cal, wr @ np.array(ptu["rover_from_camera"])


def assert_valid(tc, root):
    errs = check(root)
    tc.assertEqual(errs, [], "python-side dataset check")
    if os.path.isfile(ALPER) and os.access(ALPER, os.X_OK):
        r = subprocess.run([ALPER, "check", root], capture_output=True, text=True)
        tc.assertEqual(r.returncode, 0, "alper check: " + r.stdout + r.stderr)


class CliErrorsTest(unittest.TestCase):
    def test_bad_spec_refused_before_blender(self):
        bad = os.path.join(TMP, "bad.json")
        with open(bad, "w") as f:
            json.dump({"rocks": {"mean_distance_m": 0.1}}, f)
        r = run_cli("generate", "--scene", bad, "--out", os.path.join(TMP, "bad"), env={"ALPER_BLENDER": "/nonexistent"})
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("rocks.mean_distance_m: 0.1 is out of range, allowed [0.5, 50] m", r.stderr)
        self.assertEqual(len(r.stderr.strip().splitlines()), 1)

    def test_out_with_foreign_files_or_a_file_is_refused(self):
        out = os.path.join(TMP, "foreign")
        os.makedirs(os.path.join(out, "orbital"), exist_ok=True)
        with open(os.path.join(out, "notes.txt"), "w") as f:
            f.write("mine")
        with open(os.path.join(out, "orbital", "ortho.png"), "w") as f:
            f.write("also mine")
        r = run_cli("generate", "--scene", os.path.join(SCENES, "plane.json"), "--out", out,
                    env={"ALPER_BLENDER": "/nonexistent"})
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("is not empty and holds no ALPER dataset (notes.txt)", r.stderr)
        with open(os.path.join(out, "orbital", "ortho.png")) as f:
            self.assertEqual(f.read(), "also mine")
        a_file = os.path.join(TMP, "a_file")
        with open(a_file, "w") as f:
            f.write("x")
        r = run_cli("generate", "--scene", os.path.join(SCENES, "plane.json"), "--out", a_file,
                    env={"ALPER_BLENDER": "/nonexistent"})
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("is a file, not a folder", r.stderr)
        self.assertNotIn("Traceback", r.stderr)

    def test_missing_blender_names_install_command(self):
        r = run_cli("generate", "--scene", os.path.join(SCENES, "plane.json"), "--out", os.path.join(TMP, "nob"),
                    env={"ALPER_BLENDER": "/nonexistent/blender"})
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("apt-get install blender", r.stderr)


    def test_old_blender_is_refused(self):
        fake = os.path.join(TMP, "old_blender")
        with open(fake, "w") as f:
            f.write("#!/bin/sh\necho 'Blender 2.93.18'\n")
        os.chmod(fake, 0o755)
        r = run_cli("generate", "--scene", os.path.join(SCENES, "plane.json"), "--out", os.path.join(TMP, "old"),
                    env={"ALPER_BLENDER": fake})
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("Blender 2.93", r.stderr)
        self.assertIn("too old", r.stderr)
        self.assertIn("apt-get install blender", r.stderr)


class PlaneDepthTest(unittest.TestCase):
    def test_depth_of_flat_plane_matches_analytic_within_1mm(self):
        root, _ = generate(os.path.join(SCENES, "plane.json"), "plane")
        assert_valid(self, root)
        for frame in (0, 1):
            cal, wc = world_from_camera(root, frame)
            d = exr.read_exr_channel(os.path.join(root, "rover", "frames", "%06d" % frame, "depth.exr"))
            self.assertEqual(d.shape, (cal["height"], cal["width"]))
            v, u = np.mgrid[0:cal["height"]:5, 0:cal["width"]:5]
            ray = np.stack([(u - cal["cx"]) / cal["fx"], (v - cal["cy"]) / cal["fy"], np.ones(u.shape)], -1)
            dw = ray @ wc[:3, :3].T
            t = -wc[2, 3] / dw[..., 2]  # plane z = 0; t is the camera-z depth because ray z = 1
            m = (dw[..., 2] < 0) & (t < 12.0)
            self.assertGreater(m.sum(), 200)
            err = np.abs(d[v, u][m] - t[m])
            self.assertLess(np.nanmax(err), 0.001, "frame %d: max depth error %.4f m" % (frame, np.nanmax(err)))
            # the sky has no depth
            sky = dw[..., 2] > 0.05
            if sky.any():
                self.assertTrue(np.isnan(d[v, u][sky]).all())


class RockPositionTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.root, _ = generate(os.path.join(SCENES, "rocks.json"), "rocks")
        _, cls.rocks = read_csv(os.path.join(cls.root, "orbital", "rocks.csv"))

    def test_valid(self):
        assert_valid(self, self.root)

    def test_rocks_on_orthoimage_within_1px(self):
        with open(os.path.join(self.root, "orbital", "ortho.json")) as f:
            g = json.load(f)
        img = images.read_png(os.path.join(self.root, "orbital", "ortho.png")).astype(np.float64)
        bg = np.median(img)
        res = g["resolution_m"]
        checked = 0
        errs = []
        for rid, x, y, z, dia, h in self.rocks:
            others = np.hypot(self.rocks[:, 1] - x, self.rocks[:, 2] - y)
            if dia < 0.25 or np.sort(others)[1] < 1.0 + dia:
                continue
            col = (x - g["x0"]) / res - 0.5
            row = (g["y0"] - y) / res - 0.5
            r = int(math.ceil(dia / res)) + 2
            c0, r0 = int(round(col)), int(round(row))
            if min(c0, r0) - r < 0 or max(c0, r0) + r >= min(img.shape):
                continue
            win = img[r0 - r:r0 + r + 1, c0 - r:c0 + r + 1] - bg
            w = np.clip(win, 0, None)
            rr, cc = np.mgrid[r0 - r:r0 + r + 1, c0 - r:c0 + r + 1]
            self.assertGreater(w.sum(), 0, "rock %d not visible" % rid)
            ec, er = (w * cc).sum() / w.sum() - col, (w * rr).sum() / w.sum() - row
            self.assertLess(math.hypot(ec, er), 1.0, "rock %d: %.2f px off" % (rid, math.hypot(ec, er)))
            errs.append(math.hypot(ec, er))
            checked += 1
        self.assertGreaterEqual(checked, 3)
        print("ortho rock position error: mean %.2f px, max %.2f px over %d rocks" % (np.mean(errs), max(errs), checked))

    def test_rocks_on_left_image_where_calibration_projects_them(self):
        checked = 0
        for frame in (0, 1):
            cal, wc = world_from_camera(self.root, frame)
            K = {k: cal[k] for k in ("fx", "fy", "cx", "cy")}
            fdir = os.path.join(self.root, "rover", "frames", "%06d" % frame)
            d = exr.read_exr_channel(os.path.join(fdir, "depth.exr"))
            left = images.read_png(os.path.join(fdir, "left.png")).astype(np.float64)
            right = images.read_png(os.path.join(fdir, "right.png")).astype(np.float64)
            soil = np.median(left)
            cw = np.linalg.inv(wc)
            for rid, x, y, z, dia, h in self.rocks:
                uv, zc = camera.project(K, cw, np.array([[x, y, z + 0.5 * h]]))
                u, v = uv[0]
                iu, iv = int(round(u)), int(round(v))
                if not (zc[0] > 0.5 and 3 <= iu < cal["width"] - 3 and 3 <= iv < cal["height"] - 3) or zc[0] > 8:
                    continue
                # ground depth at that pixel if there were no rock (flat plane z = 0)
                ray = np.array([(iu - K["cx"]) / K["fx"], (iv - K["cy"]) / K["fy"], 1.0])
                dw = wc[:3, :3] @ ray
                ground = -wc[2, 3] / dw[2]
                self.assertLess(d[iv, iu], ground - 0.02, "rock %d: no rock in the depth map at (%d, %d)" % (rid, iu, iv))
                self.assertLess(abs(d[iv, iu] - zc[0]), dia, "rock %d: depth %.2f vs projected %.2f" % (rid, d[iv, iu], zc[0]))
                # the (white) rock is there in the left image; its sunlit side at least
                self.assertGreater(left[iv - 2:iv + 3, iu - 2:iu + 3].max(), soil + 30, "rock %d not in the left image" % rid)
                # right image: the same point shifted by the disparity fx * b / z
                ur = int(round(u - K["fx"] * cal["baseline_m"] / d[iv, iu]))
                if 2 <= ur < cal["width"] - 2:
                    self.assertGreater(right[iv - 2:iv + 3, ur - 2:ur + 3].max(), soil + 30,
                                       "rock %d not at its disparity in the right image" % rid)
                checked += 1
        self.assertGreaterEqual(checked, 2)


class DeterminismResumeTest(unittest.TestCase):
    FILES = ["rover/poses.csv", "rover/odometry.csv", "orbital/rocks.csv", "orbital/dtm.exr",
             "orbital/ortho.png", "rover/frames/000000/left.png", "rover/frames/000001/right.png",
             "rover/frames/000001/depth.exr"]

    def test_same_seed_identical_other_seed_differs_and_resume(self):
        tiny = os.path.join(REPO, "scenes", "tiny.json")
        a, _ = generate(tiny, "tiny_a", "--frames", "0:2")
        b, _ = generate(tiny, "tiny_b", "--frames", "0:2")
        c, _ = generate(tiny, "tiny_c", "--frames", "0:1", "--seed", "8")
        assert_valid(self, a)
        for rel in self.FILES:
            with open(os.path.join(a, rel), "rb") as fa, open(os.path.join(b, rel), "rb") as fb:
                self.assertEqual(fa.read(), fb.read(), rel + " differs between two runs with the same seed")
        for rel in ("orbital/rocks.csv", "orbital/dtm.exr"):
            with open(os.path.join(a, rel), "rb") as fa, open(os.path.join(c, rel), "rb") as fc:
                self.assertNotEqual(fa.read(), fc.read(), rel + " is the same for another seed")
        # interrupted run: frame 1 lost and the manifest not complete -> only frame 1 is rendered again
        m = os.path.join(b, "manifest.json")
        with open(m) as f:
            man = json.load(f)
        man["complete"] = False
        with open(m, "w") as f:
            json.dump(man, f)
        os.remove(os.path.join(b, "rover", "frames", "000001", "left.png"))
        _, r = generate(tiny, "tiny_b", "--frames", "0:2")
        rendered = [l for l in r.stdout.splitlines() if " frame " in l]
        self.assertEqual(len(rendered), 1, r.stdout)
        self.assertIn("frame 2/2", rendered[0])
        with open(os.path.join(a, "rover/frames/000001/left.png"), "rb") as fa, \
                open(os.path.join(b, "rover/frames/000001/left.png"), "rb") as fb:
            self.assertEqual(fa.read(), fb.read())
        assert_valid(self, b)
        # a complete dataset is skipped
        _, r = generate(tiny, "tiny_b", "--frames", "0:2")
        self.assertIn("already complete", r.stdout)
        # another scene over a dataset: regenerated in place, and the caches
        # derived from its old images are dropped with them
        os.makedirs(os.path.join(c, "derived", "stereo"), exist_ok=True)
        with open(os.path.join(c, "derived", "stereo", "stale.txt"), "w") as f:
            f.write("from the old images")
        with open(os.path.join(c, "orbital/rocks.csv"), "rb") as f:
            old_rocks = f.read()
        _, r = generate(tiny, "tiny_c", "--frames", "0:1", "--seed", "9")
        self.assertIn("holds an older dataset", r.stdout)
        self.assertFalse(os.path.exists(os.path.join(c, "derived", "stereo")),
                         "the stereo cache survived the regeneration")
        with open(os.path.join(c, "orbital/rocks.csv"), "rb") as f:
            self.assertNotEqual(f.read(), old_rocks, "rocks.csv not regenerated for the new seed")
        assert_valid(self, c)


if __name__ == "__main__":
    unittest.main()


def processes_naming(text):
    """Pids of the processes whose command line contains `text`."""
    pids = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open("/proc/%s/cmdline" % d, "rb") as f:
                if text.encode() in f.read():
                    pids.append(int(d))
        except OSError:
            pass
    return pids


class KillTest(unittest.TestCase):
    def test_killing_alper_generate_stops_blender_and_cleans_up(self):
        """kill -9 of `alper generate` mid-render: Blender goes with it and its
        temporary folder is removed; the dataset resumes and completes."""
        import signal
        import time
        out = os.path.join(TMP, "killed")
        shutil.rmtree(out, ignore_errors=True)
        tmp = tempfile.mkdtemp(prefix="alper_kill_tmp_", dir=TMP)
        env = dict(os.environ, TMPDIR=tmp)
        p = subprocess.Popen([ALPER, "generate", "--scene", os.path.join(REPO, "scenes", "tiny.json"), "--out", out],
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
        seen = []
        for line in p.stdout:
            seen.append(line)
            if "orthoimage" in line or " frame " in line:
                break
        self.assertTrue(processes_naming(out), "no process renders %s:\n%s" % (out, "".join(seen)))
        p.send_signal(signal.SIGKILL)
        p.wait()
        deadline = time.time() + 30
        while processes_naming(out) and time.time() < deadline:
            time.sleep(0.2)
        self.assertEqual(processes_naming(out), [], "Blender outlived alper")
        self.assertEqual(os.listdir(tmp), [], "temporary folders left behind")
        _, r = generate(os.path.join(REPO, "scenes", "tiny.json"), "killed")
        assert_valid(self, out)


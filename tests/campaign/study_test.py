"""`alper study run` on a two-cell study of tiny scenes, rendered by the real
Blender: the report's heatmaps; a second run with everything complete only
re-reports; kill -9 during the render, the caches and the campaign, each
followed by a rerun, ends with the rows of an uninterrupted study.

Each kill lands while the process group is stopped (SIGSTOP) at the stage it
is meant for, whatever the machine's load."""
import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import unittest

ALPER, TMP = sys.argv[1], sys.argv[2]
del sys.argv[1:3]

STUDY = {
    "description": "two tiny cells",
    "scene_set": "study_tiny",
    "campaign": {
        "methods": ["dr", "tpt", "cm", "dicor"],
        "noise": [{"initial_offset_m": 1, "step_error_m": 0.02},
                  {"initial_offset_m": 3, "initial_heading_deg": 3, "step_error_m": 0.05}],
        # Enough runs for the campaign to last long enough to be stopped in.
        "runs_per_config": 400,
        "segment_length_m": [1, 2],
        "seed": 5,
    },
}
CELLS = ["study_tiny_sun20_d2", "study_tiny_sun90_d3"]


def rows(out):
    with open(os.path.join(out, "runs.csv"), newline="") as f:
        r = list(csv.DictReader(f))
    for row in r:
        del row["runtime_ms"]
    return r


def run_study(study, out, root):
    return subprocess.run([ALPER, "study", "run", study, "--out", out, "--root", root, "--threads", "1"],
                          check=True, capture_output=True, text=True).stdout


def frames_rendered(root):
    d = os.path.join(root, CELLS[0], "rover")
    return sum(len(fs) for _, _, fs in os.walk(d)) if os.path.isdir(d) else 0


def complete(root, cell):
    try:
        with open(os.path.join(root, cell, "manifest.json")) as f:
            return json.load(f).get("complete") is True
    except (OSError, ValueError):
        return False


def caches_started(root):
    return any(os.path.isdir(os.path.join(root, c, "derived")) for c in CELLS)


def campaign_rows(out):
    try:
        with open(os.path.join(out, "runs.csv")) as f:
            return max(0, sum(1 for _ in f) - 1)
    except OSError:
        return 0


def kill_when(study, out, root, ready, timeout_s=300):
    """Starts the study, stops its process group as soon as ready() holds,
    and kills it there. Returns False when the study ended first."""
    p = subprocess.Popen([ALPER, "study", "run", study, "--out", out, "--root", root, "--threads", "1"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    t0 = time.time()
    try:
        while time.time() - t0 < timeout_s:
            if ready():
                os.killpg(p.pid, signal.SIGSTOP)
                if p.poll() is None:
                    os.killpg(p.pid, signal.SIGKILL)
                    p.wait()
                    return True
            if p.poll() is not None:
                return False
            time.sleep(0.005)
        raise AssertionError("the study did not reach the stage in %d s" % timeout_s)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()


class StudyRun(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        shutil.rmtree(TMP, ignore_errors=True)
        os.makedirs(TMP)
        cls.study = os.path.join(TMP, "study.json")
        with open(cls.study, "w") as f:
            json.dump(STUDY, f)
        cls.ref_out, cls.ref_root = os.path.join(TMP, "ref"), os.path.join(TMP, "ref_datasets")
        cls.first = run_study(cls.study, cls.ref_out, cls.ref_root)

    def test_the_report_draws_the_heatmaps_of_the_cells(self):
        self.assertIn("2 datasets (2 to render)", self.first)
        for method in STUDY["campaign"]["methods"]:
            png = os.path.join(self.ref_out, "study_heatmaps_%s.png" % method)
            self.assertTrue(os.path.isfile(png), png)
            self.assertGreater(os.path.getsize(png), 10000)
        with open(os.path.join(self.ref_out, "summary.md")) as f:
            md = f.read()
        # The generated cell table: one row per sun, one column per spacing.
        self.assertIn("### dr: estimation / success over the runs, per cell", md)
        self.assertIn("| 20 | 100 % / ", md)

    def test_a_complete_study_only_reports_again(self):
        before = rows(self.ref_out)
        t0 = time.time()
        second = run_study(self.study, self.ref_out, self.ref_root)
        self.assertIn("(0 to render)", second)
        self.assertIn("0 runs now, %d kept" % len(before), second)
        self.assertLess(time.time() - t0, 60)
        self.assertEqual(rows(self.ref_out), before)

    def test_another_study_in_the_folder_is_refused(self):
        other = os.path.join(TMP, "other.json")
        changed = json.loads(json.dumps(STUDY))
        changed["campaign"]["seed"] = 6
        with open(other, "w") as f:
            json.dump(changed, f)
        r = subprocess.run([ALPER, "study", "run", other, "--out", self.ref_out, "--root", self.ref_root],
                           capture_output=True, text=True)
        self.assertEqual(r.returncode, 1)
        self.assertIn("study.json: this folder holds another study", r.stderr)

    def test_kills_during_render_caches_and_campaign_resume_to_the_same_rows(self):
        out, root = os.path.join(TMP, "cut"), os.path.join(TMP, "cut_datasets")
        self.assertTrue(kill_when(self.study, out, root,
                                  lambda: frames_rendered(root) > 0 and not complete(root, CELLS[0])))
        self.assertFalse(complete(root, CELLS[1]))
        self.assertTrue(kill_when(self.study, out, root,
                                  lambda: caches_started(root) and campaign_rows(out) == 0))
        self.assertTrue(all(complete(root, c) for c in CELLS))
        self.assertTrue(kill_when(self.study, out, root, lambda: campaign_rows(out) >= 5))
        kept = campaign_rows(out)
        total = len(rows(self.ref_out))
        self.assertLess(kept, total)
        last = run_study(self.study, out, root)
        self.assertIn("(0 to render)", last)
        # The rows written before the last kill are kept, not run again (a
        # row cut by the kill is dropped and redone).
        done_now = int(last.split(" runs now")[0].rsplit(" ", 1)[-1])
        self.assertLessEqual(total - done_now, kept)
        self.assertGreaterEqual(total - done_now, kept - 1)
        self.assertEqual(rows(out), rows(self.ref_out))


if __name__ == "__main__":
    unittest.main(verbosity=2)

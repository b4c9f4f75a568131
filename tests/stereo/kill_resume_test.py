"""kill -9 of `alper stereo` at a point where some frames are cached and some
not, then a rerun: the products equal an uninterrupted run's, byte for byte
(meta.json's timings aside), and no temporary folder is left.

The run is stepped with SIGSTOP / SIGCONT so that the kill lands while the
process is stopped: the cache seen is the cache killed, whatever the load."""
import glob
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import unittest

ALPER, TINY, TMP = sys.argv[1], sys.argv[2], sys.argv[3]
del sys.argv[1:4]


def cache_root(d):
    roots = glob.glob(os.path.join(d, "derived", "stereo", "*"))
    return roots[0] if len(roots) == 1 else None


def cached(d):
    r = cache_root(d)
    return len(glob.glob(os.path.join(r, "[0-9]*", "meta.json"))) if r else 0


def products(d):
    r = cache_root(d)
    out = {}
    for dirpath, _, files in os.walk(r):
        for f in files:
            p = os.path.join(dirpath, f)
            rel = os.path.relpath(p, r)
            with open(p, "rb") as fh:
                data = fh.read()
            if f == "meta.json":
                m = json.loads(data)
                m.pop("timings_s", None)
                data = json.dumps(m, sort_keys=True).encode()
            out[rel] = data
    return out


class KillResume(unittest.TestCase):
    def test_a_killed_stereo_run_resumes_to_the_same_products(self):
        shutil.rmtree(TMP, ignore_errors=True)
        os.makedirs(TMP)
        ref, cut = os.path.join(TMP, "ref"), os.path.join(TMP, "cut")
        for d in (ref, cut):
            shutil.copytree(TINY, d, ignore=shutil.ignore_patterns("derived"))
        subprocess.run([ALPER, "stereo", ref, "--threads", "1", "--quiet"], check=True, stdout=subprocess.DEVNULL)
        frames = cached(ref)
        self.assertGreaterEqual(frames, 3)

        p = subprocess.Popen([ALPER, "stereo", cut, "--threads", "1", "--quiet"], stdout=subprocess.DEVNULL)
        os.kill(p.pid, signal.SIGSTOP)
        at_kill = 0
        deadline = time.time() + 120
        while time.time() < deadline:
            os.kill(p.pid, signal.SIGCONT)
            time.sleep(0.002)
            os.kill(p.pid, signal.SIGSTOP)
            at_kill = cached(cut)
            if at_kill >= 1 or p.poll() is not None:
                break
        p.send_signal(signal.SIGKILL)
        p.wait()
        self.assertGreaterEqual(at_kill, 1)
        self.assertLess(at_kill, frames, "the run finished before it could be killed")

        # A writer killed in the middle of a frame leaves its temporary folder;
        # one of a process that is gone must not survive the rerun.
        dead = subprocess.Popen(["true"])
        dead.wait()
        stale = os.path.join(cache_root(cut), ".tmp.000001.%d.1" % dead.pid)
        os.makedirs(stale)
        with open(os.path.join(stale, "disparity.exr"), "wb") as f:
            f.write(b"half a file")

        r = subprocess.run([ALPER, "stereo", cut, "--threads", "1", "--quiet"], check=True,
                           stdout=subprocess.PIPE, text=True)
        self.assertIn("%d frame(s) computed, %d already cached" % (frames - at_kill, at_kill), r.stdout)
        self.assertEqual(glob.glob(os.path.join(cache_root(cut), ".tmp.*")), [])
        a, b = products(ref), products(cut)
        self.assertEqual(sorted(a), sorted(b))
        for rel in a:
            self.assertEqual(a[rel], b[rel], rel)


if __name__ == "__main__":
    unittest.main(verbosity=2)

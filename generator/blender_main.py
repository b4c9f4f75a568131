"""Entry script run inside Blender:

    blender -b --factory-startup --python-exit-code 1 -P generator/blender_main.py -- \
        --scene S.json --out DIR [--seed N] [--frames A:B] [--samples N]

Thin: parses the arguments, resolves the spec (same code as cli.py) and calls
alper_gen.pipeline.generate. Any exception exits Blender with status 1 and
an "Error: ..." line.
"""
import argparse
import os
import signal
import sys
import traceback

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from alper_gen import pipeline, spec as spec_mod  # noqa: E402


def main(argv):
    ap = argparse.ArgumentParser(prog="blender_main.py")
    ap.add_argument("--scene", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--seed", type=int)
    ap.add_argument("--frames")
    ap.add_argument("--samples", type=int)
    ap.add_argument("--tmp", help="folder for the renders, removed by the caller")
    a = ap.parse_args(argv)
    frames = tuple(int(v) for v in a.frames.split(":")) if a.frames else None
    spec = spec_mod.apply_samples(spec_mod.load(a.scene, seed=a.seed, frames=frames), a.samples)
    pipeline.generate(spec, os.path.abspath(a.out), a.tmp)


def _stop(signum, frame):
    # Blender then exits as after an error, removing its own temporary files.
    raise SystemExit(128 + signum)


if __name__ == "__main__":
    signal.signal(signal.SIGTERM, _stop)
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    try:
        main(argv)
    except SystemExit:
        raise
    except BaseException as e:  # report and make Blender exit non-zero
        traceback.print_exc()
        print("Error: %s" % e, flush=True)
        raise  # --python-exit-code 1 turns it into Blender's exit status

"""Plan (numpy only) and generate (inside Blender) one dataset."""
from __future__ import annotations

import json
import math
import os
import shutil
import sys
import time
from typing import Any, Dict, List, Optional

import numpy as np

from . import __version__, camera, drift, exr, images, mesh, rocks, trajectory, writer
from . import spec as spec_mod
from .rng import stream
from .terrain import Terrain



def log(msg: str) -> None:
    print("ALPER: " + msg, flush=True)


class Plan:
    """Everything about a dataset that does not need Blender."""

    def __init__(self, spec: Dict[str, Any]):
        t0 = time.time()
        self.spec = spec
        self.terrain = Terrain(spec)
        self.path = trajectory.plan_path(spec)
        trajectory.check_inside(spec, self.path)
        self.acqs = trajectory.acquisitions(spec, self.terrain, self.path)
        self.odom = drift.odometry(spec, self.acqs)
        self.calib = camera.calib_json(spec)
        self.K = camera.intrinsics(spec["camera"])
        self.time_s = time.time() - t0

    def rocks(self):
        t0 = time.time()
        self.pop = rocks.populations(self.spec, self.terrain, self.path)
        lvl = 3
        self.rock_protos = rocks.prototypes(self.spec, self.spec["rocks"]["prototypes"], lvl, "rock-prototypes")
        self.gravel_protos = rocks.prototypes(self.spec, rocks.GRAVEL_PROTOTYPES, 1, "gravel-prototypes")
        self.rocks_time_s = time.time() - t0

    def tilt_stats(self) -> Dict[str, float]:
        """Median and largest tilt of the rover over the acquisitions (deg)."""
        tilt = trajectory.tilt_deg(np.array([a["R"] for a in self.acqs]))
        return {"median": round(float(np.median(tilt)), 2), "max": round(float(np.max(tilt)), 2)}

    def world_from_camera(self, acq: Dict[str, Any]) -> np.ndarray:
        return trajectory.world_from_rover(acq) @ camera.rover_from_camera(self.spec["camera"], acq["pan"], acq["tilt"])


def write_ground_truth(plan: Plan, root: str) -> List[str]:
    """Orbital DTM + rock catalogue + calibration + poses; returns the relative paths written."""
    spec = plan.spec
    o = spec["orbital"]
    T = plan.terrain
    os.makedirs(os.path.join(root, "orbital"), exist_ok=True)
    os.makedirs(os.path.join(root, "rover", "frames"), exist_ok=True)
    dtm = T.raster(o["dtm_resolution_m"]).astype(np.float32)
    exr.write_exr(os.path.join(root, "orbital", "dtm.exr"), {"Y": dtm})
    writer.write_json(os.path.join(root, "orbital", "dtm.json"),
                      writer.georef(T.half_x, T.half_y, o["dtm_resolution_m"], dtm.shape[1], dtm.shape[0]))
    writer.write_rocks(os.path.join(root, "orbital", "rocks.csv"), plan.pop)
    writer.write_json(os.path.join(root, "rover", "calib.json"), plan.calib)
    writer.write_poses(os.path.join(root, "rover", "poses.csv"), plan.acqs)
    writer.write_poses(os.path.join(root, "rover", "odometry.csv"), plan.odom)
    return ["orbital/dtm.exr", "orbital/dtm.json", "orbital/rocks.csv", "rover/calib.json",
            "rover/poses.csv", "rover/odometry.csv"]


def ortho_json(spec: Dict[str, Any], w: int, h: int) -> Dict[str, Any]:
    t, o = spec["terrain"], spec["orbital"]
    g = writer.georef(t["size_x_m"] / 2, t["size_y_m"] / 2, o["ortho_resolution_m"], w, h)
    g["sun"] = {"elevation_deg": spec["sun"]["orbital"]["elevation_deg"], "azimuth_deg": spec["sun"]["orbital"]["azimuth_deg"]}
    g["gsd_blur_px"] = o["blur_sigma_px"]
    g["noise_sigma_dn"] = o["noise_sigma_dn"]
    return g


def _with_defaults(scene: Dict[str, Any], defaults: Dict[str, Any]) -> Dict[str, Any]:
    """scene with the keys it lacks taken from defaults (recursively): a key
    added to the schema later, at its default, describes the same scene."""
    out = dict(scene)
    for k, v in defaults.items():
        if k not in out:
            out[k] = v
        elif isinstance(v, dict) and isinstance(out[k], dict):
            out[k] = _with_defaults(out[k], v)
    return out


def _shaping(spec: Dict[str, Any]) -> Dict[str, Any]:
    """The spec without the terrain keys its relief does not read: the hills
    shape hilly ground and the undulation under craters, the craters only
    cratered ground, the heightmap only its own relief."""
    out = dict(spec)
    t = dict(out.get("terrain", {}))
    relief = t.get("relief")
    if relief not in ("hilly", "cratered"):
        t.pop("hills", None)
    if relief != "cratered":
        t.pop("craters", None)
    if relief != "heightmap":
        t.pop("heightmap", None)
    out["terrain"] = t
    return out


def _has(tree: Dict[str, Any], path: str) -> bool:
    for k in path.split("."):
        if not isinstance(tree, dict) or k not in tree:
            return False
        tree = tree[k]
    return True


def same_scene(prev: Dict[str, Any], spec: Dict[str, Any]) -> Optional[str]:
    stored = prev.get("scene", {})
    cur = _shaping(spec)
    # A key the scene reads that was added with a change of output, absent
    # from the stored scene: the dataset was made before that change.
    for path, what in spec_mod.changed_output_keys():
        if _has(cur, path) and not _has(stored, path):
            return "scene rendered before %s (%s)" % (what, path)
    ps = _shaping(_with_defaults(stored, spec_mod.defaults()))
    if ps != cur:
        keys = [k for k in set(ps) | set(cur) if ps.get(k) != cur.get(k)]
        return "scene differs in %s" % ", ".join(sorted(keys))
    if prev.get("generator", {}).get("version") != __version__:
        return "generator version %s != %s" % (prev.get("generator", {}).get("version"), __version__)
    return None


def build_scene(spec: Dict[str, Any], plan: Plan) -> Dict[str, Any]:
    """Build the whole Blender scene from a plan (after plan.rocks())."""
    import bpy
    from . import render, scene_build

    t0 = time.time()
    V, Q, C, mstats = mesh.build(spec, plan.terrain, plan.path)
    t_mesh = time.time() - t0
    scene_build.reset_scene()
    render.configure(spec)
    soil = scene_build.soil_material(spec)
    me = scene_build.mesh_from_arrays("terrain", V, Q, smooth=True)
    scene_build.set_vertex_colors(me, "albedo", C)
    me.materials.append(soil)
    scene_build._link(bpy.data.objects.new("terrain", me))
    rock_mat = scene_build.rock_material(spec)
    pop = plan.pop
    burial = spec["rocks"]["burial_fraction"]
    for kind_name, kinds, protos in (("rocks", (1, 2), plan.rock_protos), ("gravel", (0,), plan.gravel_protos)):
        sel = np.isin(pop["kind"], kinds)
        if not sel.any():
            continue
        sub = {k: v[sel] for k, v in pop.items() if isinstance(v, np.ndarray)}
        scl, z0 = rocks.instance_transforms(sub, protos, burial)
        pos = np.stack([sub["x"], sub["y"], z0], 1)
        rot = np.stack([np.zeros(len(z0)), np.zeros(len(z0)), sub["yaw"]], 1)
        scene_build.add_rock_population(kind_name, pos, rot, scl, sub["proto"], sub["tint"], protos, rock_mat, True)
    sun = scene_build.add_sun(spec)
    scene_build.add_sky(spec)
    cam = scene_build.add_rover_camera(spec)
    ortho_cam = scene_build.add_ortho_camera(spec, float(V[:, 2].max()) + 50.0)
    return {"sun": sun, "cam": cam, "ortho_cam": ortho_cam, "mesh_stats": mstats, "mesh_numpy_s": round(t_mesh, 3)}


# The caches under derived/ that are computed from the dataset's images,
# keyed by their options only: stale once the images change.
IMAGE_CACHES = ("stereo", "cm", "dicor")


def remove_previous(root: str, prev: Dict[str, Any]) -> None:
    """Removes an older dataset at root before it is regenerated in place:
    the files its manifest lists, the image caches under derived/ and the
    frame folders left empty. Every listed path is checked first: one that
    leaves the dataset (absolute, '..', a symlink out), names derived/ (the
    user's products) or is not a file raises ValueError and nothing is
    removed."""
    real_root = os.path.realpath(root)
    files = prev.get("files", {})
    if not isinstance(files, dict):
        raise ValueError("%s: 'files' must be an object of relative paths" % os.path.join(root, "manifest.json"))
    doomed = []
    for rel in files:
        full = os.path.realpath(os.path.join(root, rel))
        inside = os.path.commonpath([real_root, full]) == real_root and full != real_root
        first = os.path.relpath(full, real_root).split(os.sep)[0] if inside else ""
        if os.path.isabs(rel) or not inside or first == "derived" or first == "manifest.json":
            raise ValueError("%s lists %r, outside the dataset's own files: nothing removed; fix the manifest "
                             "or choose another --out" % (os.path.join(root, "manifest.json"), rel))
        if os.path.isfile(full):
            doomed.append(full)
    for full in doomed:
        os.remove(full)
    os.remove(os.path.join(root, "manifest.json"))
    for name in IMAGE_CACHES:
        cache = os.path.join(root, "derived", name)
        if os.path.isdir(cache) and not os.path.islink(cache):
            shutil.rmtree(cache)
    frames_dir = os.path.join(root, "rover", "frames")
    if os.path.isdir(frames_dir):
        for d in os.listdir(frames_dir):
            if os.path.isdir(os.path.join(frames_dir, d)) and not os.listdir(os.path.join(frames_dir, d)):
                os.rmdir(os.path.join(frames_dir, d))


def generate(spec: Dict[str, Any], root: str, tmp_dir: Optional[str] = None) -> Dict[str, Any]:
    """Generate (or resume) the dataset at root. Runs inside Blender.
    Renders go through tmp_dir (a folder the caller removes), or through a
    temporary folder of its own."""
    import bpy
    from . import render, scene_build

    t_start = time.time()
    os.makedirs(root, exist_ok=True)
    prev = writer.Manifest.load_previous(root)
    if prev is not None:
        why = same_scene(prev, spec)
        if why and prev.get("format") != writer.FORMAT:
            raise RuntimeError("%s holds a manifest.json that is not an ALPER dataset: choose another --out" % root)
        if why:
            # another scene or generator version: nothing to resume, regenerate in place
            log("%s: %s holds an older dataset (%s): regenerating it" % (spec["name"], root, why))
            remove_previous(root, prev)
            prev = None
        if prev is not None and prev.get("complete") is True:
            log("%s: already complete (%d frames), nothing to do" % (spec["name"], prev.get("frame_count", 0)))
            return prev
    man = writer.Manifest(root, spec, bpy.app.version_string)
    timings = man.data["timings"]

    # -- plan and ground truth ---------------------------------------------
    t0 = time.time()
    plan = Plan(spec)
    plan.rocks()
    gt = write_ground_truth(plan, root)
    prev_files = (prev or {}).get("files", {})
    stale = any(rel in prev_files and prev_files[rel]["sha256"] != writer.sha256(os.path.join(root, rel)) for rel in gt)
    if stale:
        log("ground truth changed since the interrupted run: rendering everything again")
        prev = None
    man.add(gt)
    man.data["frame_count"] = len(plan.acqs)
    man.data["stats"] = {"rocks": {k: v for k, v in plan.pop["stats"].items()},
                         "catalogued_rocks": int(np.sum(plan.pop["diameter"] >= 0.2)),
                         "craters": int(len(plan.terrain.craters)),
                         "path_length_m": trajectory.path_length(plan.path),
                         "rover_tilt_deg": plan.tilt_stats()}
    timings["plan_s"] = round(time.time() - t0, 3)
    timings["plan_cpu_s"] = round(time.process_time(), 3)
    man.save()
    log("%s: planned %d frames, %d rocks >= 0.2 m, %d gravel, %d craters, rover tilt median %.1f deg, max %.1f (%.1f s)" % (
        spec["name"], len(plan.acqs), man.data["stats"]["catalogued_rocks"], plan.pop["stats"]["gravel"],
        len(plan.terrain.craters), man.data["stats"]["rover_tilt_deg"]["median"],
        man.data["stats"]["rover_tilt_deg"]["max"], time.time() - t0))

    # -- Blender scene ---------------------------------------------------------
    t0 = time.time()
    c0 = time.process_time()
    scene = build_scene(spec, plan)
    timings["scene_build_cpu_s"] = round(time.process_time() - c0, 3)
    sun, cam, ortho_cam, mstats = scene["sun"], scene["cam"], scene["ortho_cam"], scene["mesh_stats"]
    timings["scene_build_s"] = round(time.time() - t0, 3)
    timings["mesh_numpy_s"] = scene["mesh_numpy_s"]
    man.data["stats"]["mesh"] = mstats
    log("%s: scene built in %.1f s (terrain %d vertices, %d quads)" % (spec["name"], time.time() - t0,
                                                                     mstats["vertices"], mstats["quads"]))

    import tempfile
    own = tmp_dir is None
    tmp_dir = tempfile.mkdtemp(prefix="alper_render_") if own else tmp_dir
    try:
        _render_all(spec, plan, root, man, prev, scene, tmp_dir, timings, t_start)
    finally:
        if own:
            shutil.rmtree(tmp_dir, ignore_errors=True)
    return man.data


def _render_all(spec, plan, root, man, prev, scene, tmp_dir, timings, t_start) -> None:
    import bpy
    from . import render, scene_build

    sun, cam, ortho_cam = scene["sun"], scene["cam"], scene["ortho_cam"]
    tmp_base = os.path.join(tmp_dir, "render")
    sc = bpy.context.scene
    # -- orbital orthoimage ------------------------------------------------------
    o = spec["orbital"]
    t = spec["terrain"]
    w_out = int(round(t["size_x_m"] / o["ortho_resolution_m"]))
    h_out = int(round(t["size_y_m"] / o["ortho_resolution_m"]))
    ortho_files = ["orbital/ortho.png", "orbital/ortho.json"]
    if man.verified(prev, ortho_files):
        log("%s: orthoimage already done" % spec["name"])
    else:
        t0 = time.time()
        c0 = time.process_time()
        scene_build.point_sun(sun, spec["sun"]["orbital"]["elevation_deg"], spec["sun"]["orbital"]["azimuth_deg"])
        sc.render.resolution_x = w_out * o["oversample"]
        sc.render.resolution_y = h_out * o["oversample"]
        sc.cycles.samples = o["samples"]
        rgb = render.render_mono(ortho_cam, tmp_base)
        dn = render.ortho_to_dn(spec, rgb)
        images.write_png(os.path.join(root, "orbital", "ortho.png"), dn)
        writer.write_json(os.path.join(root, "orbital", "ortho.json"), ortho_json(spec, w_out, h_out))
        man.add(ortho_files)
        man.save()
        timings["ortho_render_s"] = round(time.time() - t0, 3)
        timings["ortho_render_cpu_s"] = round(time.process_time() - c0, 3)
        log("%s: orthoimage %dx%d rendered in %.1f s" % (spec["name"], w_out, h_out, time.time() - t0))

    # -- rover frames --------------------------------------------------------------
    scene_build.point_sun(sun, spec["sun"]["rover"]["elevation_deg"], spec["sun"]["rover"]["azimuth_deg"])
    sc.render.resolution_x = spec["camera"]["width"]
    sc.render.resolution_y = spec["camera"]["height"]
    sc.cycles.samples = spec["render"]["samples"]
    gain = render.rover_exposure(spec)
    sigma = spec["camera"]["noise_sigma_dn"]
    n = len(plan.acqs)
    done_times: List[float] = []
    done_cpu: List[float] = []
    t_frames = time.time()
    for acq in plan.acqs:
        k = acq["frame"]
        rel = "rover/frames/%06d" % k
        files = [rel + "/left.png", rel + "/right.png", rel + "/depth.exr"]
        if man.verified(prev, files):
            continue
        t0 = time.time()
        c0 = time.process_time()
        os.makedirs(os.path.join(root, rel), exist_ok=True)
        scene_build.set_matrix(cam, camera.blender_from_opencv(plan.world_from_camera(acq)))
        left, right, depth = render.render_stereo(cam, tmp_base)
        rng = stream(spec["seed"], "camera-noise", k)
        images.write_png(os.path.join(root, files[0]), render.to_grey8(left, gain, sigma, rng))
        images.write_png(os.path.join(root, files[1]), render.to_grey8(right, gain, sigma, rng))
        exr.write_exr(os.path.join(root, files[2]), {"Y": depth})
        man.add(files)
        man.save()
        dt = time.time() - t0
        done_times.append(dt)
        done_cpu.append(time.process_time() - c0)
        left_n = n - k - 1
        mean = float(np.mean(done_times[-10:]))
        log("%s: frame %d/%d  %.2f s/frame  ETA %s" % (spec["name"], k + 1, n, dt, _hms(mean * left_n)))
    if done_times:
        timings["frames_render_s"] = round(time.time() - t_frames, 3)
        timings["frame_first_s"] = round(done_times[0], 3)
        timings["frame_mean_s"] = round(float(np.mean(done_times[1:] if len(done_times) > 1 else done_times)), 3)
        timings["frame_first_cpu_s"] = round(done_cpu[0], 3)
        timings["frame_mean_cpu_s"] = round(float(np.mean(done_cpu[1:] if len(done_cpu) > 1 else done_cpu)), 3)
    if prev:
        for k, v in prev.get("timings", {}).items():
            timings.setdefault("previous_" + k, v)
    timings["total_s"] = round(time.time() - t_start, 3)
    man.save(complete=True)
    log("%s: complete, %d frames in %s" % (spec["name"], n, _hms(time.time() - t_start)))


def _hms(s: float) -> str:
    s = int(round(s))
    return "%dm%02ds" % (s // 60, s % 60) if s >= 60 else "%ds" % s

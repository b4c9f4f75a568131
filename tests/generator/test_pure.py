"""Generator maths without Blender (python3 -m unittest). Every test asserts a measured quantity."""
import json
import math
import os
import sys
import tempfile
import unittest

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(REPO, "generator"))

from alper_gen import camera, drift, exr, images, mesh, rocks, spec, trajectory  # noqa: E402
from alper_gen.terrain import Terrain  # noqa: E402


def resolved(**over):
    return spec.resolve(over)


class SpecTest(unittest.TestCase):
    def test_defaults_are_complete_and_valid(self):
        s = spec.resolve({})
        self.assertEqual(s["terrain"]["size_x_m"], 80.0)
        self.assertEqual(s["acquisition"]["step_m"], 0.30)
        self.assertEqual(s["sun"]["orbital"]["elevation_deg"], 45.0)

    def test_unknown_key_names_path(self):
        with self.assertRaises(spec.SpecError) as cm:
            spec.resolve({"terrain": {"hils": {}}})
        self.assertIn("terrain.hils: unknown key", str(cm.exception))
        self.assertIn("hills", str(cm.exception))

    def test_wrong_type_and_range_name_path_and_range(self):
        with self.assertRaises(spec.SpecError) as cm:
            spec.resolve({"rocks": {"mean_distance_m": "far"}})
        self.assertIn("rocks.mean_distance_m", str(cm.exception))
        self.assertIn("[0.5, 50]", str(cm.exception))
        with self.assertRaises(spec.SpecError) as cm:
            spec.resolve({"sun": {"rover": {"elevation_deg": 95}}})
        msg = str(cm.exception)
        self.assertIn("sun.rover.elevation_deg: 95 is out of range", msg)
        self.assertIn("[5, 90]", msg)
        with self.assertRaises(spec.SpecError) as cm:
            spec.resolve({"terrain": {"relief": "mountains"}})
        self.assertIn('"flat"', str(cm.exception))
        with self.assertRaises(spec.SpecError):
            spec.resolve({"camera": {"width": 640.5}})

    def test_doc_is_in_sync_with_schema(self):
        with open(os.path.join(REPO, "docs", "scene-spec.md")) as f:
            doc = f.read()
        self.assertIn(spec.markdown_table(), doc, "docs/scene-spec.md is stale: regenerate with cli.py spec-doc")

    def test_all_scene_files_validate(self):
        for root, _, files in os.walk(os.path.join(REPO, "scenes")):
            for f in files:
                if f.endswith(".json") and "sets" not in root:
                    s = spec.load(os.path.join(root, f))
                    trajectory.check_inside(s, trajectory.plan_path(s))

    def test_the_train_and_heldout_sets_list_every_scene_of_their_folder(self):
        # `alper datasets build --set NAME` renders what the set lists; a scene
        # left out of it is one a study names but a fresh machine never renders.
        for name in ("train", "heldout"):
            with open(os.path.join(REPO, "scenes", "sets", name + ".json")) as f:
                listed = sorted(json.load(f)["scenes"])
            present = sorted(name + "/" + f for f in os.listdir(os.path.join(REPO, "scenes", name))
                             if f.endswith(".json"))
            self.assertEqual(listed, present, "scenes/sets/%s.json" % name)


class SameSceneTest(unittest.TestCase):
    def manifest(self, scene):
        from alper_gen import __version__
        return {"scene": scene, "generator": {"version": __version__}}

    def test_only_the_keys_a_relief_reads_make_another_scene(self):
        from alper_gen import pipeline
        flat = spec.resolve({})
        old = json.loads(json.dumps(flat))
        old["terrain"]["hills"].update(amplitude_m=2.5, persistence=0.45)  # the first hilly defaults
        self.assertIsNone(pipeline.same_scene(self.manifest(old), flat))
        hilly = spec.resolve({"terrain": {"relief": "hilly"}})
        old = json.loads(json.dumps(hilly))
        old["terrain"]["hills"]["persistence"] = 0.45
        self.assertIn("terrain", pipeline.same_scene(self.manifest(old), hilly))
        old["terrain"]["hills"]["persistence"] = 0.3
        old["terrain"]["craters"]["coverage"] = 1.0  # not read on hilly ground
        self.assertIsNone(pipeline.same_scene(self.manifest(old), hilly))
        # a cratered dataset rendered before the craters near the path were eased
        cratered = spec.resolve({"terrain": {"relief": "cratered"}})
        old = json.loads(json.dumps(cratered))
        self.assertIsNone(pipeline.same_scene(self.manifest(old), cratered))
        del old["terrain"]["craters"]["max_path_wall_slope_deg"]
        self.assertIn("eased", pipeline.same_scene(self.manifest(old), cratered))


class RemovePreviousTest(unittest.TestCase):
    """Regenerating an older dataset in place removes only its own files."""

    def make(self, tmp):
        root = os.path.join(tmp, "ds")
        for rel in ("rover/frames/000000/left.png", "orbital/ortho.png", "derived/stereo/k/x.exr",
                    "derived/localize/trajectories.png"):
            os.makedirs(os.path.dirname(os.path.join(root, rel)), exist_ok=True)
            open(os.path.join(root, rel), "w").close()
        open(os.path.join(root, "manifest.json"), "w").close()
        outside = os.path.join(tmp, "precious.txt")
        open(outside, "w").close()
        return root, outside

    def test_own_files_and_image_caches_go_the_rest_stays(self):
        from alper_gen import pipeline
        with tempfile.TemporaryDirectory() as tmp:
            root, outside = self.make(tmp)
            pipeline.remove_previous(root, {"files": {"rover/frames/000000/left.png": "h", "orbital/ortho.png": "h"}})
            self.assertFalse(os.path.exists(os.path.join(root, "orbital/ortho.png")))
            self.assertFalse(os.path.exists(os.path.join(root, "rover/frames/000000")))
            self.assertFalse(os.path.exists(os.path.join(root, "derived/stereo")))
            self.assertFalse(os.path.exists(os.path.join(root, "manifest.json")))
            # the user's products and everything outside stay
            self.assertTrue(os.path.exists(os.path.join(root, "derived/localize/trajectories.png")))
            self.assertTrue(os.path.exists(outside))

    def test_a_path_out_of_the_dataset_removes_nothing(self):
        from alper_gen import pipeline
        with tempfile.TemporaryDirectory() as tmp:
            root, outside = self.make(tmp)
            os.symlink(tmp, os.path.join(root, "up"))
            for bad in ("../precious.txt", outside, "up/precious.txt", "derived/localize/trajectories.png",
                        "rover/../../precious.txt"):
                with self.assertRaises(ValueError) as cm:
                    pipeline.remove_previous(root, {"files": {"orbital/ortho.png": "h", bad: "h"}})
                self.assertIn(repr(bad), str(cm.exception))
                self.assertIn("manifest.json", str(cm.exception))
                self.assertTrue(os.path.exists(outside), bad)
                self.assertTrue(os.path.exists(os.path.join(root, "orbital/ortho.png")), bad)
                self.assertTrue(os.path.exists(os.path.join(root, "manifest.json")), bad)


class CameraTest(unittest.TestCase):
    def test_blender_flip(self):
        m = np.eye(4)
        b = camera.blender_from_opencv(m)
        # OpenCV forward (+z) is Blender's -z, OpenCV down (+y) is Blender's -y
        np.testing.assert_allclose(b[:3, :3] @ np.array([0, 0, -1.0]), [0, 0, 1.0])
        np.testing.assert_allclose(b[:3, :3] @ np.array([0, 1.0, 0]), [0, -1.0, 0])
        np.testing.assert_allclose(camera.opencv_from_blender(b), m)

    def test_ptu(self):
        c = resolved()["camera"]
        m0 = camera.rover_from_camera(c, 0, 0)
        np.testing.assert_allclose(m0[:3, 2], [1, 0, 0], atol=1e-12)  # looks forward
        np.testing.assert_allclose(m0[:3, 0], [0, -1, 0], atol=1e-12)  # x right
        np.testing.assert_allclose(m0[:3, 3], [c["mast_x_m"], c["baseline_m"] / 2, c["mast_height_m"]])
        up = camera.rover_from_camera(c, 0, 10)
        self.assertAlmostEqual(math.degrees(math.asin(up[2, 2])), 10.0, places=9)
        left = camera.rover_from_camera(c, 90, 0)
        np.testing.assert_allclose(left[:3, 2], [0, 1, 0], atol=1e-12)
        # right camera = left + baseline along the camera x axis: still baseline/2 right of the mast
        right_c = m0[:3, 3] + c["baseline_m"] * m0[:3, 0]
        self.assertAlmostEqual(right_c[1], -c["baseline_m"] / 2)

    def test_projection_of_principal_ray(self):
        s = resolved()
        K = camera.intrinsics(s["camera"])
        self.assertAlmostEqual(K["cx"], 319.5)
        m = camera.rover_from_camera(s["camera"], 0, 0)
        uv, z = camera.project(K, np.linalg.inv(m), m[:3, 3] + 5 * m[:3, 2])
        np.testing.assert_allclose(uv[0], [K["cx"], K["cy"]], atol=1e-9)
        self.assertAlmostEqual(z[0], 5.0)

    def test_quaternion_roundtrip(self):
        rng = np.random.default_rng(3)
        for _ in range(50):
            q = rng.normal(size=4)
            q /= np.linalg.norm(q)
            q = q if q[0] >= 0 else -q
            q2 = camera.quat_from_matrix(camera.matrix_from_quat(q))
            np.testing.assert_allclose(q2, q, atol=1e-9)
            self.assertGreaterEqual(q2[0], 0)


class RockTest(unittest.TestCase):
    def _nn(self, s):
        T = Terrain(s)
        P = trajectory.plan_path(s)
        pop = rocks.populations(s, T, P)
        m = pop["kind"] == 1
        x, y = pop["x"][m], pop["y"][m]
        d = np.hypot(x[:, None] - x[None], y[:, None] - y[None])
        np.fill_diagonal(d, np.inf)
        nn = d.min(axis=1)
        # border correction: only rocks farther from the edge than from their neighbour
        inner = (T.half_x - np.abs(x) > nn) & (T.half_y - np.abs(y) > nn)
        return pop, nn[inner].mean(), m

    def test_mean_nearest_neighbour_distance_presets(self):
        # 200 m x 200 m: >= 1100 rocks for the 6 m preset, so the sampling error of the mean is ~ 1.6 %
        for d in (2.0, 4.0, 6.0):
            s = spec.resolve({"terrain": {"size_x_m": 200, "size_y_m": 200}, "rocks": {"mean_distance_m": d},
                              "trajectory": {"length_m": 20}})
            pop, mean_nn, m = self._nn(s)
            self.assertLess(abs(mean_nn / d - 1), 0.15, "preset %g m: measured %.2f m" % (d, mean_nn))
            dm = pop["diameter"][m]
            self.assertGreaterEqual(dm.min(), 0.2)
            self.assertLessEqual(dm.max(), 1.0)

    def test_spacing_reading_and_uniform_sizes(self):
        # "spacing": one rock per d^2, i.e. 4 times the nearest-neighbour reading's count,
        # so the mean nearest-neighbour distance halves; "uniform": mean diameter mid-range
        base = {"terrain": {"size_x_m": 120, "size_y_m": 120}, "rocks": {"mean_distance_m": 4.0},
                "trajectory": {"length_m": 20}}
        nn_pop, nn_mean, nn_m = self._nn(spec.resolve(base))
        sp = spec.resolve({**base, "rocks": {"mean_distance_m": 4.0, "distance_meaning": "spacing",
                                             "size_law": "uniform"}})
        sp_pop, sp_mean, sp_m = self._nn(sp)
        self.assertLess(abs(sp_m.sum() / nn_m.sum() / 4 - 1), 0.05)
        self.assertLess(abs(sp_mean / 2.0 - 1), 0.15, "measured %.2f m" % sp_mean)
        d = sp_pop["diameter"][sp_m]
        self.assertLess(abs(d.mean() - 0.6), 0.03)
        self.assertGreater(np.mean(d >= 0.3), 0.8)
        self.assertLess(np.mean(nn_pop["diameter"][nn_m] >= 0.3), 0.3)  # Golombek: mostly near 20 cm

    def test_no_overlap_and_path_clearance(self):
        s = resolved()
        T = Terrain(s)
        P = trajectory.plan_path(s)
        pop = rocks.populations(s, T, P)
        x, y, r = pop["x"], pop["y"], pop["diameter"] / 2
        big = pop["kind"] > 0
        xb, yb, rb = x[big], y[big], r[big]
        d = np.hypot(xb[:, None] - xb[None], yb[:, None] - yb[None]) - (rb[:, None] + rb[None])
        np.fill_diagonal(d, np.inf)
        self.assertGreater(d.min(), 0.0)
        main = pop["kind"] == 1
        dp = np.min(np.hypot(x[main][:, None] - P[::20, 0][None], y[main][:, None] - P[::20, 1][None]), axis=1)
        self.assertGreater((dp - r[main]).min(), s["rocks"]["path_clearance_m"] - 0.05)

    def test_golombek_counts_match_area_fraction(self):
        # the k found for 4 m gives, by integrating the area of n(D), the cumulative-area law F_k
        lam = 1 / 64.0
        k = rocks.abundance_for_density(lam, 0.2, 1.0)
        q = rocks.golombek_q(k)
        D = np.linspace(0.2, 1.0, 20001)
        n = 4 * k * q / math.pi * np.exp(-q * D) / D ** 2
        area = np.trapz(n * math.pi * D ** 2 / 4, D)
        self.assertLess(abs(area / (k * (math.exp(-q * 0.2) - math.exp(-q * 1.0))) - 1), 1e-3)
        self.assertLess(abs(np.trapz(n, D) / lam - 1), 1e-3)

    def test_diameter_and_height_of_instances(self):
        s = resolved()
        T = Terrain(s)
        pop = rocks.populations(s, T, trajectory.plan_path(s))
        protos = rocks.prototypes(s, s["rocks"]["prototypes"], 3, "rock-prototypes")
        sel = pop["kind"] == 1
        sub = {k: v[sel] for k, v in pop.items() if isinstance(v, np.ndarray)}
        scl, z0 = rocks.instance_transforms(sub, protos, s["rocks"]["burial_fraction"])
        errs, herrs = [], []
        for i in range(min(100, len(z0))):
            v = protos[sub["proto"][i]][0] * scl[i]
            errs.append(rocks.horizontal_diameter(v[:, :2]) / sub["diameter"][i] - 1)
            herrs.append(z0[i] + v[:, 2].max() - sub["z"][i] - sub["height"][i])
        self.assertLess(np.abs(errs).max(), 0.01)  # < 1 % of the diameter
        self.assertLess(np.abs(herrs).max(), 1e-9)


class PathRocksTest(unittest.TestCase):
    def test_counts_average_to_the_expectation_over_seeds(self):
        # scripts/path_rocks.py: over 8 seeds of the 6 m study field the rocks
        # of >= 0.6 m near the path average to what the density promises
        # (Poisson: the mean of 8 counts of ~13.5 is within 10 % at 1 sigma;
        # leaving out the share of sizes above the limit, one half, would be
        # 50 % off), and a bad seed range is refused with the value named.
        import subprocess
        tool = os.path.join(REPO, "scripts", "path_rocks.py")
        scene = os.path.join(REPO, "scenes", "studies", "cm_sparse.json")
        out = subprocess.run([sys.executable, tool, scene, "--seeds", "27-34", "--min-diameter-m", "0.6"], capture_output=True, text=True,
                             check=True).stdout.splitlines()
        self.assertEqual(len(out), 8)
        counts, expected = [], []
        for line in out:
            words = line.split()
            counts.append(int(words[2]))
            expected.append(float(words[words.index("expected") - 1]))
        self.assertAlmostEqual(min(expected), max(expected))  # the same field size and path
        self.assertLess(abs(np.mean(counts) / expected[0] - 1), 0.25)
        bad = subprocess.run([sys.executable, tool, scene, "--seeds", "5-3"], capture_output=True, text=True)
        self.assertNotEqual(bad.returncode, 0)
        self.assertIn("'5-3' ends before it starts", bad.stderr)


class CraterTest(unittest.TestCase):
    def test_fresh_profile_depth_and_rim(self):
        s = spec.resolve({"terrain": {"relief": "cratered", "size_x_m": 200, "size_y_m": 200,
                                      "craters": {"degraded_fraction": 0.0, "coverage": 0.08,
                                                  "background_amplitude_m": 0.0,
                                                  "max_path_wall_slope_deg": 89.0}}})
        T = Terrain(s)
        c = T.craters
        checked = 0
        for i, (cx, cy, D, *_r) in enumerate(c):
            others = np.delete(c, i, axis=0)
            # another crater's ejecta reaches 2 D_o; we measure out to 1.75 D
            gap = np.hypot(others[:, 0] - cx, others[:, 1] - cy) - 2.0 * others[:, 2] - 1.75 * D
            if (gap < 0).any() or abs(cx) > T.half_x - 2 * D or abs(cy) > T.half_y - 2 * D:
                continue  # measure isolated craters only
            R = D / 2
            r = np.linspace(0, 1.6 * R, 161)
            a = np.linspace(0, 2 * np.pi, 36, endpoint=False)
            X = cx + r[:, None] * np.cos(a)[None]
            Y = cy + r[:, None] * np.sin(a)[None]
            z = T.height(X, Y).mean(axis=1)  # azimuthal mean profile
            rim = z.max()
            floor = z[:10].min()
            ring = T.height(cx + 3.5 * R * np.cos(a), cy + 3.5 * R * np.sin(a)).mean()
            self.assertLess(abs((rim - floor) / D / s["terrain"]["craters"]["depth_ratio"] - 1), 0.20)
            self.assertLess(abs((rim - ring) / D / s["terrain"]["craters"]["rim_ratio"] - 1), 0.20)
            checked += 1
        self.assertGreater(checked, 3)

    def test_craters_on_the_path_are_eased(self):
        scene = os.path.join(REPO, "scenes", "paper17", "p17_12_cratered_sun20.json")
        steep = spec.load(scene)
        steep["terrain"]["craters"]["max_path_wall_slope_deg"] = 89.0
        T0 = Terrain(steep)
        P = trajectory.plan_path(steep)
        # as drawn, the straight path crosses fresh walls no rover drives
        with self.assertRaises(spec.SpecError) as cm:
            trajectory.acquisitions(steep, T0, P)
        self.assertIn("rover.max_tilt_deg", str(cm.exception))
        s = spec.load(scene)
        T = Terrain(s)
        tilt = trajectory.tilt_deg(np.array([a["R"] for a in trajectory.acquisitions(s, T, P)]))
        self.assertLess(tilt.max(), s["terrain"]["craters"]["max_path_wall_slope_deg"] + 3.0)
        self.assertGreater(np.percentile(tilt, 90), 8.0)  # the path still goes through craters
        # only craters near the path changed, and only in depth and rim, by one factor each
        near = np.array([np.min(np.hypot(P[::10, 0] - c[0], P[::10, 1] - c[1])) <= c[2] + 1.0 for c in T0.craters])
        changed = np.any(T.craters != T0.craters, axis=1)
        self.assertGreater(changed.sum(), 0)
        self.assertFalse(np.any(changed & ~near))
        np.testing.assert_array_equal(T.craters[:, [0, 1, 2, 5]], T0.craters[:, [0, 1, 2, 5]])
        np.testing.assert_allclose(T.craters[changed, 3] / T0.craters[changed, 3],
                                   T.craters[changed, 4] / T0.craters[changed, 4])

    def test_size_frequency_coverage(self):
        s = spec.resolve({"terrain": {"relief": "cratered", "size_x_m": 400, "size_y_m": 400}})
        T = Terrain(s)
        cov = np.sum(math.pi * T.craters[:, 2] ** 2 / 4) / (400 * 400)
        self.assertLess(abs(cov / s["terrain"]["craters"]["coverage"] - 1), 0.25)


class HeightmapTest(unittest.TestCase):
    def test_png_and_exr_heightmaps_are_sampled_at_pixel_centres(self):
        with tempfile.TemporaryDirectory() as d:
            hm = np.random.default_rng(4).uniform(0, 1, (16, 20))
            for name in ("h.png", "h.exr"):
                path = os.path.join(d, name)
                if name.endswith(".png"):
                    images.write_png(path, np.rint(hm * 65535).astype(np.uint16))
                    ref = np.rint(hm * 65535) / 65535
                else:
                    exr.write_exr(path, {"Y": hm.astype(np.float32)})
                    ref = hm.astype(np.float32).astype(np.float64)
                s = spec.resolve({"terrain": {"relief": "heightmap", "size_x_m": 40, "size_y_m": 32,
                                              "micro_relief": {"amplitude_m": 0.0},
                                              "heightmap": {"path": path, "scale_m": 8.0, "offset_m": -1.0}},
                                  "trajectory": {"length_m": 4, "margin_m": 10}})
                T = Terrain(s)
                z = T.raster(2.0)  # 2 m pixels = the heightmap's own pixels, row 0 = north
                np.testing.assert_allclose(z, ref * 8.0 - 1.0, atol=1e-6)


    def test_a_bad_heightmap_is_named_before_anything_is_built(self):
        with tempfile.TemporaryDirectory() as d:
            good = np.random.default_rng(5).uniform(0, 1, (8, 8))
            images.write_png(os.path.join(d, "good.png"), np.rint(good * 255).astype(np.uint8))
            exr.write_exr(os.path.join(d, "good.exr"), {"Y": good.astype(np.float32)})
            with open(os.path.join(d, "good.png"), "rb") as f:
                png = f.read()
            with open(os.path.join(d, "good.exr"), "rb") as f:
                exr_bytes = f.read()
            idat = png.index(b"IDAT") + 4
            nan = good.astype(np.float32)
            nan[3, 5] = np.nan
            exr.write_exr(os.path.join(d, "nan.exr"), {"Y": nan})
            images.write_png(os.path.join(d, "one.png"), np.zeros((1, 1), dtype=np.uint8))
            bad = {
                "text.png": (b"not an image\n", "not a PNG"),
                "truncated.png": (png[:30], "not a readable heightmap"),
                "corrupt_idat.png": (png[:idat] + bytes(b ^ 0x5A for b in png[idat:idat + 12]) + png[idat + 12:],
                                     "not a readable heightmap"),
                "no_channels.exr": (exr_bytes.replace(b"channels", b"chonnels"), "no 'channels' attribute"),
                "truncated.exr": (exr_bytes[:len(exr_bytes) // 2], "not a readable heightmap"),
                "one.png": (None, "expected at least 2 x 2"),
                "nan.exr": (None, "expected finite heights"),
            }
            for name, (data, words) in bad.items():
                path = os.path.join(d, name)
                if data is not None:
                    with open(path, "wb") as f:
                        f.write(data)
                scene = os.path.join(d, "scene.json")
                with open(scene, "w") as f:
                    json.dump({"terrain": {"relief": "heightmap", "heightmap": {"path": path}}}, f)
                with self.assertRaises(spec.SpecError, msg=name) as cm:
                    spec.load(scene)
                self.assertIn("terrain.heightmap.path: " + path, str(cm.exception), name)
                self.assertIn(words, str(cm.exception), name)
            for name in ("good.png", "good.exr"):
                with open(scene, "w") as f:
                    json.dump({"terrain": {"relief": "heightmap", "heightmap": {"path": os.path.join(d, name)}}}, f)
                spec.load(scene)


class MeshTest(unittest.TestCase):
    def test_no_cracks_and_close_to_surface(self):
        s = spec.resolve({"terrain": {"relief": "hilly", "size_x_m": 24, "size_y_m": 24,
                                      "mesh": {"fine_radius_m": 2, "mid_radius_m": 5}},
                          "trajectory": {"length_m": 4, "margin_m": 6}})
        T = Terrain(s)
        P = trajectory.plan_path(s)
        V, Q, C, st = mesh.build(s, T, P)
        self.assertEqual(len(C), len(V))
        lv = mesh.tile_levels(s, P)
        self.assertGreater(len(set(lv["n"].ravel().tolist())), 2)
        # every vertex that lies on a tile edge must lie on the (straight) edge of each neighbouring
        # tile: sample the coarse mesh's edges and compare heights
        key = np.round(V[:, :2].astype(np.float64) * 1e4).astype(np.int64)
        order = np.lexsort((key[:, 1], key[:, 0]))
        k2 = key[order]
        same = np.all(k2[1:] == k2[:-1], axis=1)
        dz = np.abs(V[order][1:, 2] - V[order][:-1, 2])[same]
        self.assertLess(dz.max(), 1e-4)  # coincident vertices of neighbouring tiles agree (0.1 mm)
        # fine tiles: vertices on the true surface to within the band-limit residual
        fine = lv["levels"]["fine"]
        inner = np.abs(V[:, :2]).max(axis=1) < 1.0
        err = np.abs(V[inner, 2] - T.height(V[inner, 0], V[inner, 1]))
        self.assertLess(err.max(), 0.003)


class TrajectoryDriftTest(unittest.TestCase):
    def test_continuous_spacing_and_terrain_following(self):
        s = spec.resolve({"terrain": {"relief": "hilly"}})
        T = Terrain(s)
        P = trajectory.plan_path(s)
        self.assertAlmostEqual(trajectory.path_length(P), 40.0, delta=0.02)
        acq = trajectory.acquisitions(s, T, P)
        p = np.array([a["p"] for a in acq])
        step = np.linalg.norm(np.diff(p[:, :2], axis=0), axis=1)
        self.assertLess(np.abs(step - 0.30).max(), 0.005)
        self.assertEqual(len(acq), 134)
        # the rover origin is on the ground below the body centre
        self.assertLess(np.abs(p[:, 2] - T.height(p[:, 0], p[:, 1])).max(), 1e-9)
        # and its attitude follows the slope: z axis = wheel-plane normal, pitch up to a few degrees
        tilt = [math.degrees(math.acos(a["R"][2, 2])) for a in acq]
        self.assertGreater(max(tilt), 1.0)

    def test_panorama(self):
        s = spec.resolve({"acquisition": {"mode": "panorama"}, "trajectory": {"length_m": 7.0}})
        acq = trajectory.acquisitions(s, Terrain(s), trajectory.plan_path(s))
        pans = [a["pan"] for a in acq]
        self.assertEqual(len(acq), 3 * 5)
        self.assertAlmostEqual(pans[0] - pans[2] + s["camera"]["hfov_deg"], 150.0)
        self.assertTrue(np.allclose(acq[0]["p"], acq[2]["p"]))

    def test_trajectory_types(self):
        for t in ({"type": "arc", "arc_radius_m": 20}, {"type": "random_turns"},
                  {"type": "waypoints", "waypoints": [[-10, -5], [0, 3], [10, -2]]}):
            s = spec.resolve({"trajectory": t})
            P = trajectory.plan_path(s)
            trajectory.check_inside(s, P)
            seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
            self.assertLess(seg.max(), 0.02)
        s = spec.resolve({"trajectory": {"type": "waypoints", "waypoints": [[-10, -5], [0, 3], [10, -2]]}})
        P = trajectory.plan_path(s)
        for w in s["trajectory"]["waypoints"]:
            self.assertLess(np.hypot(*(P - w).T).min(), 0.02)

    def test_drift_model(self):
        s = spec.resolve({"odometry": {"scale_error_pct": 5.0, "heading_drift_deg_per_m": 0.0,
                                       "position_noise_m_per_sqrt_m": 0.0, "heading_noise_deg_per_sqrt_m": 0.0}})
        acq = trajectory.acquisitions(s, Terrain(s), trajectory.plan_path(s))
        od = drift.odometry(s, acq)
        gt_d = np.linalg.norm(acq[-1]["p"][:2] - acq[0]["p"][:2])
        od_d = np.linalg.norm(od[-1]["p"][:2] - od[0]["p"][:2])
        self.assertLess(abs(od_d / gt_d - 1.05), 1e-3)
        np.testing.assert_allclose(od[0]["p"], acq[0]["p"])
        s["odometry"].update(scale_error_pct=0.0, heading_drift_deg_per_m=0.5)
        od = drift.odometry(s, acq)
        yaw = lambda R: math.degrees(math.atan2(R[1, 0], R[0, 0]))
        dist = sum(np.linalg.norm(acq[k]["p"][:2] - acq[k - 1]["p"][:2]) for k in range(1, len(acq)))
        self.assertAlmostEqual(yaw(od[-1]["R"]) - yaw(acq[-1]["R"]), 0.5 * dist, delta=0.01)

    def test_hills_a_rover_drives(self):
        s = spec.resolve({"terrain": {"relief": "hilly"}})
        P = trajectory.plan_path(s)
        tilt = trajectory.tilt_deg(np.array([a["R"] for a in trajectory.acquisitions(s, Terrain(s), P)]))
        self.assertGreater(np.median(tilt), 4.0)  # hilly, not flat
        self.assertLess(tilt.max(), 25.0)
        # the hills of the first defaults (2.5 m r.m.s., persistence 0.45) tilted it past 40 deg
        steep = spec.resolve({"terrain": {"relief": "hilly", "hills": {"amplitude_m": 2.5, "persistence": 0.45}}})
        with self.assertRaises(spec.SpecError) as cm:
            trajectory.acquisitions(steep, Terrain(steep), P)
        self.assertIn("rover.max_tilt_deg", str(cm.exception))
        self.assertIn("terrain.hills.amplitude_m", str(cm.exception))

    def test_trajectory_outside_terrain_is_refused(self):
        s = spec.resolve({"trajectory": {"length_m": 70}})
        with self.assertRaises(spec.SpecError) as cm:
            trajectory.check_inside(s, trajectory.plan_path(s))
        self.assertIn("trajectory", str(cm.exception))


class IoTest(unittest.TestCase):
    def test_exr_png_roundtrip_and_determinism(self):
        with tempfile.TemporaryDirectory() as d:
            a = np.random.default_rng(1).normal(size=(33, 47)).astype(np.float32)
            a[3, 4] = np.nan
            for comp in (exr.NO_COMPRESSION, exr.ZIP_COMPRESSION):
                p1, p2 = os.path.join(d, "a.exr"), os.path.join(d, "b.exr")
                exr.write_exr(p1, {"Y": a}, comp)
                exr.write_exr(p2, {"Y": a}, comp)
                self.assertEqual(open(p1, "rb").read(), open(p2, "rb").read())
                np.testing.assert_array_equal(exr.read_exr(p1)["Y"], a)
            for dt in (np.uint8, np.uint16):
                img = (np.random.default_rng(2).uniform(0, 1, (21, 30)) * np.iinfo(dt).max).astype(dt)
                p = os.path.join(d, "a.png")
                images.write_png(p, img)
                np.testing.assert_array_equal(images.read_png(p), img)

    def test_same_seed_same_ground_truth_other_seed_differs(self):
        def gt(seed):
            s = spec.resolve({"seed": seed, "terrain": {"relief": "cratered"}})
            T = Terrain(s)
            P = trajectory.plan_path(s)
            pop = rocks.populations(s, T, P)
            return np.concatenate([pop["x"], pop["y"], T.raster(1.0).ravel()])
        np.testing.assert_array_equal(gt(5), gt(5))
        self.assertFalse(np.array_equal(gt(5)[:50], gt(6)[:50]))


if __name__ == "__main__":
    unittest.main()

"""The Python reader (python/alper) on the tiny dataset, against the C++
reader (dump_pixel.cpp), and on a campaign run here with the built `alper`."""
import json
import math
import os
import re
import shutil
import subprocess
import warnings

import numpy as np
import pytest

import alper
from alper import dataset as D


def dump(dump_pixel_bin, tiny_dir, *queries):
    out = subprocess.run([dump_pixel_bin, tiny_dir, *queries], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert len(lines) == len(queries), out.stdout
    return [line.split() for line in lines]


def same_float32(a, b):
    """Equal as float32 (dump_pixel prints floats with %.9g, which round-trips
    them), NaN equal to NaN."""
    a, b = np.float32(a), np.float32(b)
    return bool((np.isnan(a) and np.isnan(b)) or a == b)


# ------------------------------------------------------------ every file

def test_reads_every_file_of_the_dataset(tiny_dir):
    ds = alper.Dataset(tiny_dir)
    cam = ds.camera
    assert ds.name == "tiny" and ds.frame_count == ds.manifest["frame_count"] == len(ds.frames) > 0
    frame_file = re.compile(r"rover/frames/(\d{6})/(left\.png|right\.png|depth\.exr)\Z")
    read = set()
    for rel in ds.manifest["files"]:
        m = frame_file.match(rel)
        if m:
            f = ds.frames[int(m.group(1))]
            if m.group(2) == "depth.exr":
                z = f.depth()
                assert z.dtype == np.float32 and z.shape == (cam.height, cam.width)
                finite = z[np.isfinite(z)]
                assert finite.size > 0 and (finite > 0).all()
                assert (np.isnan(z) | np.isfinite(z)).all()
            else:
                img = f.left() if m.group(2) == "left.png" else f.right()
                assert img.dtype == np.uint8 and img.shape == (cam.height, cam.width)
                assert 0 < img.mean() < 255
        elif rel == D.ORTHO:
            o = ds.ortho()
            assert o.dtype == np.uint16 and o.shape == (ds.ortho_georef.height, ds.ortho_georef.width)
        elif rel == D.DTM:
            dtm = ds.dtm()
            assert dtm.data.dtype == np.float32 and np.isfinite(dtm.data).all()
            assert dtm.georef == ds.dtm_georef
        elif rel == D.ORTHO_INFO:
            info = alper.read_ortho_info(ds.path(rel))
            assert info == ds.ortho_info and abs(np.linalg.norm(info.direction_to_sun()) - 1) < 1e-12
        elif rel == D.DTM_INFO:
            assert alper.read_georef(ds.path(rel)) == ds.dtm_georef
        elif rel == D.ROCKS:
            rocks = alper.read_rocks(ds.path(rel))
            assert rocks.dtype.names == alper.ROCK_COLUMNS and len(np.unique(rocks["id"])) == len(rocks) > 0
            assert (rocks["diameter_m"] >= 0.2).all()
        elif rel == D.CALIB:
            calib = alper.read_calibration(ds.path(rel))
            assert calib.camera == cam and cam.rectified and cam.baseline_m > 0
            for s in calib.ptu:
                r = s.rover_from_camera[:3, :3]
                assert np.allclose(r @ r.T, np.eye(3), atol=1e-9)
        elif rel in (D.POSES, D.ODOMETRY):
            p = alper.read_poses(ds.path(rel))
            assert p.dtype.names == alper.POSE_COLUMNS and (p["frame"] == np.arange(ds.frame_count)).all()
            q = np.stack([p[c] for c in ("qw", "qx", "qy", "qz")], axis=1)
            assert np.allclose(np.linalg.norm(q, axis=1), 1, atol=1e-6)
        else:
            pytest.fail("%s: a file the test does not read through the reader" % rel)
        read.add(rel)
    expected = {D.ORTHO, D.ORTHO_INFO, D.DTM, D.DTM_INFO, D.ROCKS, D.CALIB, D.POSES, D.ODOMETRY}
    for f in range(ds.frame_count):
        expected |= {D.left_path(f), D.right_path(f), D.depth_path(f)}
    assert read == expected
    # The first pose is shared; odometry then drifts from the ground truth.
    assert ds.poses[0] == ds.odometry[0]
    w = ds.world_from_camera(0)
    assert np.allclose(w, D.pose_matrix(ds.poses[0]) @ ds.ptu(0).rover_from_camera)


# --------------------------------------------------------- against C++

def test_depth_pixels_equal_the_cpp_readers(tiny_dir, dump_pixel_bin):
    ds = alper.Dataset(tiny_dir)
    h, w = ds.camera.height, ds.camera.width
    queries, expected = [], []
    for f in range(ds.frame_count):
        z = ds.depth(f)
        nan_rc = np.argwhere(np.isnan(z))
        assert len(nan_rc) > 0, "frame %d has no sky pixel" % f
        pixels = [(0, 0), (h - 1, w - 1), (h // 2, w // 3), tuple(nan_rc[len(nan_rc) // 2])]
        for r, c in pixels:
            queries.append("depth:%d:%d:%d" % (f, r, c))
            expected.append(float(z[r, c]))
    got = [float(v[0]) for v in dump(dump_pixel_bin, tiny_dir, *queries)]
    for q, a, b in zip(queries, expected, got):
        assert same_float32(a, b), "%s: Python %r, C++ %r" % (q, a, b)
    assert any(math.isnan(v) for v in got) and any(math.isfinite(v) for v in got)


def test_ortho_pixels_map_to_the_cpp_readers_world(tiny_dir, dump_pixel_bin):
    ds = alper.Dataset(tiny_dir)
    g = ds.ortho_georef
    pixels = [(0, 0), (g.width - 1, g.height - 1), (-0.5, -0.5), (12.25, 40.75), (g.width - 0.5, 3)]
    got = dump(dump_pixel_bin, tiny_dir, *["ortho:%r:%r" % p for p in pixels])
    for (col, row), (x, y) in zip(pixels, got):
        assert g.pixel_to_world(col, row) == (float(x), float(y)), (col, row)
    # (-0.5, -0.5) is the north-west corner.
    assert g.pixel_to_world(-0.5, -0.5) == (g.x0, g.y0)


def test_dtm_samples_and_counts_equal_the_cpp_readers(tiny_dir, dump_pixel_bin):
    ds = alper.Dataset(tiny_dir)
    dtm = ds.dtm()
    g = dtm.georef
    points = [(0.0, 0.0), (-3.3, 4.7), (g.x0 + 0.5 * g.resolution_m, g.y0 - 0.5 * g.resolution_m),
              (g.x1 - 0.01, g.y1 + 0.01), (g.x1 + 1, 0.0)]
    got = dump(dump_pixel_bin, tiny_dir, *["dtm:%r:%r" % p for p in points], "info")
    for (x, y), (bilinear, nearest) in zip(points, got):
        assert same_float32(dtm.sample_bilinear(x, y), float(bilinear)), (x, y)
        assert same_float32(dtm.sample_nearest(x, y), float(nearest)), (x, y)
    assert got[-1] == [ds.name, str(ds.frame_count), str(len(ds.rocks))]


def test_exr_reader_equals_opencv_on_every_exr(tiny_dir):
    cv2 = pytest.importorskip("cv2")
    ds = alper.Dataset(tiny_dir)
    for rel in [D.DTM] + [D.depth_path(f) for f in range(ds.frame_count)]:
        ref = cv2.imread(ds.path(rel), cv2.IMREAD_UNCHANGED)
        assert ref is not None, rel
        assert np.array_equal(alper.read_exr(ds.path(rel)), ref, equal_nan=True), rel


# --------------------------------------------------------------- georef

@pytest.mark.parametrize("georef", [
    alper.Georef(x0=-10.0, y0=10.0, resolution_m=0.25, width=80, height=80),
    alper.Georef(x0=1234.5, y0=-678.9, resolution_m=0.37, width=301, height=97),
])
def test_georef_round_trip(georef):
    rng = np.random.default_rng(1)
    col = rng.uniform(-0.5, georef.width - 0.5, 1000)
    row = rng.uniform(-0.5, georef.height - 0.5, 1000)
    x, y = georef.pixel_to_world(col, row)
    assert georef.contains(x, y).all()
    c2, r2 = georef.world_to_pixel(x, y)
    assert np.abs(c2 - col).max() < 1e-9 and np.abs(r2 - row).max() < 1e-9
    # Integers are pixel centres; rows go south.
    x0, y0 = georef.pixel_to_world(0, 0)
    assert (x0, y0) == (georef.x0 + 0.5 * georef.resolution_m, georef.y0 - 0.5 * georef.resolution_m)
    assert georef.pixel_to_world(0, 1)[1] < y0 and georef.pixel_to_world(1, 0)[0] > x0
    assert georef.world_to_pixel(x0, y0) == pytest.approx((0.0, 0.0), abs=1e-9)
    assert not georef.contains(georef.x1, georef.y0 - 0.1) and not georef.contains(georef.x0 + 0.1, georef.y1)


def test_georef_ranges_are_checked():
    with pytest.raises(alper.Error, match=r"^m\.json: resolution_m must be in"):
        alper.Georef.from_json({"x0": 0, "y0": 0, "resolution_m": 0, "width": 2, "height": 2}, "m.json")
    with pytest.raises(alper.Error, match=r"^m\.json: key 'width' must be an integer, got number \(2\.5\)"):
        alper.Georef.from_json({"x0": 0, "y0": 0, "resolution_m": 1, "width": 2.5, "height": 2}, "m.json")


# ------------------------------------------------------------ EXR codecs

@pytest.mark.parametrize("codec", ["NO", "RLE", "ZIPS", "ZIP"])
def test_exr_compressions(tmp_path, codec):
    cv2 = pytest.importorskip("cv2")
    rng = np.random.default_rng(2)
    a = rng.normal(size=(37, 23)).astype(np.float32)
    a[3, 4] = np.nan
    a[:, 7] = 5.0  # runs, for RLE
    path = str(tmp_path / ("%s.exr" % codec))
    assert cv2.imwrite(path, a, [cv2.IMWRITE_EXR_COMPRESSION, getattr(cv2, "IMWRITE_EXR_COMPRESSION_" + codec),
                                 cv2.IMWRITE_EXR_TYPE, cv2.IMWRITE_EXR_TYPE_FLOAT])
    assert alper.exr_channel_names(path) == ["Y"]
    assert np.array_equal(alper.read_exr(path), a, equal_nan=True)
    half = str(tmp_path / ("%s_half.exr" % codec))
    assert cv2.imwrite(half, a, [cv2.IMWRITE_EXR_COMPRESSION, getattr(cv2, "IMWRITE_EXR_COMPRESSION_" + codec),
                                 cv2.IMWRITE_EXR_TYPE, cv2.IMWRITE_EXR_TYPE_HALF])
    assert np.array_equal(alper.read_exr(half), a.astype(np.float16).astype(np.float32), equal_nan=True)


def test_exr_unsupported_codec_names_the_file(tmp_path):
    cv2 = pytest.importorskip("cv2")
    path = str(tmp_path / "piz.exr")
    cv2.imwrite(path, np.ones((4, 4), np.float32), [cv2.IMWRITE_EXR_COMPRESSION, cv2.IMWRITE_EXR_COMPRESSION_PIZ])
    with pytest.raises(alper.Error, match=re.escape(path) + ": EXR compression PIZ, expected NONE, RLE, ZIPS or ZIP"):
        alper.read_exr(path)


# ---------------------------------------------------------- bad files

def _truncate(path, keep=0.5):
    data = open(path, "rb").read()
    open(path, "wb").write(data[:int(len(data) * keep)])


def _edit_text(path, old, new):
    text = open(path).read()
    assert old in text, (path, old)
    open(path, "w").write(text.replace(old, new, 1))


def _edit_json(path, change):
    j = json.load(open(path))
    change(j)
    json.dump(j, open(path, "w"))


def _write_gray16(path):
    import cv2
    cv2.imwrite(path, np.zeros((128, 160), np.uint16))


# (file, how it is broken, what reads it, pattern the message must match
# after the file's path)
CORRUPTIONS = [
    (D.POSES, lambda p: _edit_text(p, "\n1,10.000000,-0.500000,", "\n1,10.000000,abc,"),
     "open", r":3: column 'x': 'abc' is not a number"),
    (D.ODOMETRY, lambda p: _edit_text(p, "\n1,", "\n7,"), "open", r":3: frame 7, expected 1"),
    (D.CALIB, lambda p: _truncate(p), "open", r": invalid JSON: .* at line \d+, column \d+"),
    (D.CALIB, lambda p: _edit_json(p, lambda j: j.update(rectified=False)), "open",
     r": key 'rectified' is false"),
    (D.ORTHO_INFO, lambda p: _edit_json(p, lambda j: j.pop("resolution_m")), "open",
     r": missing key 'resolution_m'"),
    (D.ORTHO_INFO, lambda p: _edit_json(p, lambda j: j["sun"].update(azimuth_deg=360)), "open",
     r": key 'sun.azimuth_deg' must be in \[0, 360\), got 360"),
    (D.DTM_INFO, os.remove, "open", r": file not found"),
    (D.ROCKS, lambda p: _edit_text(p, "\n2,", "\n1,"), "open", r":3: duplicate rock id 1"),
    (D.MANIFEST, lambda p: _edit_json(p, lambda j: j.update(complete=False)), "open",
     r": the dataset is not complete"),
    (D.MANIFEST, lambda p: _edit_json(p, lambda j: j.update(frame_count=99)), "poses",
     r": \d+ frames, the manifest says 99"),
    (D.DTM, _truncate, "dtm", r": not a readable EXR file \(truncated"),
    (D.depth_path(1), lambda p: open(p, "wb").write(b"not an exr"), "depth1",
     r": not an OpenEXR file \(bad magic number\)"),
    (D.left_path(2), _truncate, "left2", r": truncated PNG \(no IEND chunk at the end\)"),
    (D.right_path(0), _write_gray16, "right0", r": expected an 8-bit grey PNG, got 1 channel\(s\), 16-bit"),
    (D.ORTHO, lambda p: open(p, "wb").write(b"GIF89a"), "ortho", r": not a PNG file \(bad signature\)"),
]


@pytest.mark.parametrize("rel,corrupt,reader,message", CORRUPTIONS,
                         ids=["%s-%d" % (c[0], i) for i, c in enumerate(CORRUPTIONS)])
def test_a_bad_file_is_named_in_the_error(tiny_dir, tmp_path, rel, corrupt, reader, message):
    copy = str(tmp_path / "tiny")
    shutil.copytree(tiny_dir, copy, ignore=shutil.ignore_patterns("derived"))
    corrupt(os.path.join(copy, rel))
    # The error names the file as the dataset path joins it.
    named = re.escape(os.path.join(copy, D.POSES if reader == "poses" else rel))
    with pytest.raises(alper.Error, match="^" + named + message):
        ds = alper.Dataset(copy)
        assert reader not in ("open", "poses"), "Dataset() accepted the broken %s" % rel
        if reader == "dtm":
            ds.dtm()
        elif reader == "ortho":
            ds.ortho()
        else:
            kind, frame = reader[:-1], int(reader[-1])
            getattr(ds, kind)(frame)


def test_a_missing_file_is_a_file_not_found_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="^" + re.escape(str(tmp_path / "runs.csv")) + ": file not found"):
        alper.read_runs(tmp_path)
    with pytest.raises(alper.Error, match=": dataset folder not found"):
        alper.Dataset(tmp_path / "none")


# ------------------------------------------------------------ campaign

@pytest.fixture(scope="module")
def campaign_dir(alper_bin, tiny_dir, tmp_path_factory):
    out = str(tmp_path_factory.mktemp("campaign") / "out")
    r = subprocess.run([alper_bin, "campaign", "--datasets", os.path.abspath(tiny_dir), "--methods", "dr",
                        "--runs", "3", "--out", out], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return out


def test_runs_and_summary(campaign_dir):
    runs = alper.read_runs(campaign_dir)
    assert [r["run_id"] for r in runs] == [0, 1, 2]
    assert list(runs[0]) == list(alper.RUN_COLUMN_NAMES)
    for r in runs:
        assert r["method"] == "dr" and r["estimated"] is True and r["reason"] == ""
        assert isinstance(r["estimates"], int) and isinstance(r["error_xy_m"], float)
        assert r["terrain"].startswith("scene.terrain.relief=")
    s = alper.read_summary(campaign_dir)
    dr = s["methods"]["dr"]
    assert s["runs"] == dr["runs"] == len(runs) == 3
    assert dr["estimates"] == alper.runs_column(runs, "estimated").sum()
    assert dr["estimation_rate"] == alper.runs_column(runs, "estimated").mean()
    assert dr["mean_error_m"] == pytest.approx(alper.runs_column(runs, "error_xy_m").mean(), abs=1e-12)
    assert alper.runs_column(runs, "runtime_ms").dtype == np.float64


def test_runs_cut_line_legacy_columns_and_bad_cell(campaign_dir, tmp_path):
    text = open(os.path.join(campaign_dir, "runs.csv")).read()
    (tmp_path / "runs.csv").write_text(text[:-10])  # the last line cut by a kill
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert [r["run_id"] for r in alper.read_runs(tmp_path)] == [0, 1]
    assert "last line is cut" in str(caught[0].message)
    # A runs.csv from before the drift columns reads as without drift.
    lines = [l.split(",") for l in text.splitlines()]
    at = lines[0].index("scale_error_pct")
    (tmp_path / "runs.csv").write_text("\n".join(",".join(l[:at] + l[at + 2:]) for l in lines) + "\n")
    legacy = alper.read_runs(tmp_path)
    assert len(legacy) == 3 and legacy[0]["scale_error_pct"] == legacy[0]["heading_drift_deg_per_m"] == 0.0
    assert legacy[0]["estimated"] is True
    lines[2][lines[0].index("estimates")] = "many"
    (tmp_path / "runs.csv").write_text("\n".join(",".join(l) for l in lines) + "\n")
    with pytest.raises(alper.Error, match="^" + re.escape(str(tmp_path / "runs.csv")) +
                       r":3: column 'estimates': 'many' is not a number"):
        alper.read_runs(tmp_path)
    (tmp_path / "summary.json").write_text('{"runs": 3, "methods": {}}')
    with pytest.raises(alper.Error, match=r"summary\.json: missing key 'success_threshold_m'"):
        alper.read_summary(tmp_path)

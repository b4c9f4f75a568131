"""Cycles settings, one multiview render per stereo pair, and the post-processing (bpy + numpy)."""
from __future__ import annotations

import math
import os
from typing import Any, Dict, Tuple

import bpy
import numpy as np

from . import exr
from .rng import stream

LUMA = np.array([0.2126, 0.7152, 0.0722])


def configure(spec: Dict[str, Any]) -> None:
    sc = bpy.context.scene
    r = spec["render"]
    sc.render.engine = "CYCLES"
    cy = sc.cycles
    cy.device = "CPU"
    cy.samples = r["samples"]
    cy.use_adaptive_sampling = False
    cy.use_denoising = False
    cy.seed = r["cycles_seed"]
    cy.use_animated_seed = False
    cy.max_bounces = r["max_bounces"]
    cy.diffuse_bounces = r["max_bounces"]
    cy.glossy_bounces = 0
    cy.transmission_bounces = 0
    cy.volume_bounces = 0
    cy.transparent_max_bounces = 0
    cy.caustics_reflective = False
    cy.caustics_refractive = False
    cy.sample_clamp_indirect = 5.0
    sc.render.use_persistent_data = True
    threads = r["threads"] or int(os.environ.get("ALPER_THREADS", "0") or 0)
    if threads > 0:
        sc.render.threads_mode = "FIXED"
        sc.render.threads = threads
    sc.render.resolution_percentage = 100
    sc.render.pixel_aspect_x = sc.render.pixel_aspect_y = 1.0
    sc.render.use_stamp = False
    sc.render.use_stamp_date = sc.render.use_stamp_time = sc.render.use_stamp_render_time = False
    sc.render.use_stamp_frame = sc.render.use_stamp_scene = sc.render.use_stamp_camera = False
    sc.render.use_stamp_filename = sc.render.use_stamp_lens = sc.render.use_stamp_memory = False
    sc.render.use_stamp_hostname = sc.render.use_stamp_marker = sc.render.use_stamp_frame_range = False
    sc.render.metadata_input = "SCENE"
    sc.render.film_transparent = False
    sc.view_settings.view_transform = "Standard"
    sc.view_settings.look = "None"
    sc.view_settings.exposure = 0.0
    sc.view_settings.gamma = 1.0
    vl = sc.view_layers[0]
    vl.use_pass_combined = True
    vl.use_pass_z = True
    im = sc.render.image_settings
    im.file_format = "OPEN_EXR_MULTILAYER"
    im.color_depth = "32"
    im.exr_codec = "NONE"
    im.views_format = "INDIVIDUAL"
    sc.render.views_format = "STEREO_3D"


def _channels(path: str) -> Tuple[np.ndarray, np.ndarray]:
    ch = exr.read_exr(path)
    def pick(suffix: str) -> np.ndarray:
        for k, v in ch.items():
            if k.endswith(suffix):
                return v
        raise RuntimeError("%s: no channel *%s (has %s)" % (path, suffix, sorted(ch)))
    rgb = np.stack([pick("Combined.R"), pick("Combined.G"), pick("Combined.B")], axis=-1)
    return rgb, pick("Depth.Z")


def render_still(path: str) -> None:
    bpy.context.scene.render.filepath = path
    res = bpy.ops.render.render(write_still=True)
    if "FINISHED" not in res:
        raise RuntimeError("Blender render failed (%s)" % res)


def render_stereo(cam_obj, tmp_base: str) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Render both eyes in one multiview pass; returns linear RGB left, right and left depth."""
    sc = bpy.context.scene
    sc.camera = cam_obj
    sc.render.use_multiview = True
    sc.render.views_format = "STEREO_3D"
    render_still(tmp_base + ".exr")
    left, depth = _channels(tmp_base + "_L.exr")
    right, _ = _channels(tmp_base + "_R.exr")
    for p in (tmp_base + "_L.exr", tmp_base + "_R.exr"):
        os.remove(p)
    depth = depth.astype(np.float32)
    depth[~(depth < 1e8)] = np.nan  # background (sky) reads 1e10
    return left, right, depth


def render_mono(cam_obj, tmp_base: str) -> np.ndarray:
    sc = bpy.context.scene
    sc.camera = cam_obj
    sc.render.use_multiview = False
    render_still(tmp_base + ".exr")
    rgb, _ = _channels(tmp_base + ".exr")
    os.remove(tmp_base + ".exr")
    return rgb


def srgb_oetf(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def rover_exposure(spec: Dict[str, Any]) -> float:
    """Linear gain that maps flat soil under the rover sun (and sky) to 18 % grey, times camera.exposure."""
    soil = float(np.dot(LUMA, spec["soil"]["color"]))
    e = math.sin(math.radians(spec["sun"]["rover"]["elevation_deg"])) + spec["sky"]["ambient_fraction"]
    return 0.18 / (soil * e) * spec["camera"]["exposure"]


def to_grey8(rgb: np.ndarray, gain: float, noise_sigma: float, rng: np.random.Generator) -> np.ndarray:
    y = (rgb @ LUMA) * gain
    v = srgb_oetf(y) * 255.0
    if noise_sigma > 0:
        v = v + rng.standard_normal(v.shape) * noise_sigma
    return np.clip(np.rint(v), 0, 255).astype(np.uint8)


def gaussian_blur(img: np.ndarray, sigma: float) -> np.ndarray:
    if sigma <= 0:
        return img
    rad = int(math.ceil(3.5 * sigma))
    k = np.exp(-0.5 * (np.arange(-rad, rad + 1) / sigma) ** 2)
    k /= k.sum()
    out = img
    for axis in (0, 1):
        pad = [(0, 0), (0, 0)]
        pad[axis] = (rad, rad)
        p = np.pad(out, pad, mode="reflect")
        acc = np.zeros_like(out)
        n = out.shape[axis]
        for i, w in enumerate(k):
            acc += w * (p[i:i + n, :] if axis == 0 else p[:, i:i + n])
        out = acc
    return out


def ortho_to_dn(spec: Dict[str, Any], rgb: np.ndarray) -> np.ndarray:
    """HiRISE-like product: blur (in output px), box down-sample, noise, 16-bit DN (linear)."""
    o = spec["orbital"]
    os_ = o["oversample"]
    y = (rgb.astype(np.float64) @ LUMA) * o["gain_dn"]
    y = gaussian_blur(y, o["blur_sigma_px"] * os_)
    h, w = y.shape
    y = y.reshape(h // os_, os_, w // os_, os_).mean(axis=(1, 3))
    rng = stream(spec["seed"], "ortho-noise")
    if o["noise_sigma_dn"] > 0:
        y = y + rng.standard_normal(y.shape) * o["noise_sigma_dn"]
    return np.clip(np.rint(y), 0, 65535).astype(np.uint16)

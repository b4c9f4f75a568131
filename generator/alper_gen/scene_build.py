"""Build the Blender scene (bpy): terrain mesh, rock instances, materials, sun, sky, cameras.

All geometry is computed by the numpy modules and handed to Blender with
``foreach_set``; rocks and gravel are Geometry-Nodes instances of a few
dozen prototype meshes, driven by point attributes.
"""
from __future__ import annotations

import math
from typing import Any, Dict, List, Tuple

import bpy
import numpy as np
from mathutils import Matrix, Vector

from . import rocks as rocks_mod
from .rng import stream


def reset_scene() -> bpy.types.Scene:
    for coll in (bpy.data.objects, bpy.data.meshes, bpy.data.lights, bpy.data.cameras, bpy.data.materials,
                 bpy.data.node_groups, bpy.data.worlds):
        for item in list(coll):
            coll.remove(item)
    for c in list(bpy.data.collections):
        bpy.data.collections.remove(c)
    return bpy.context.scene


def mesh_from_arrays(name: str, verts: np.ndarray, faces: np.ndarray, smooth: bool = True) -> bpy.types.Mesh:
    """A mesh from (V, 3) vertices and (F, k) faces of equal size k, without Python loops."""
    me = bpy.data.meshes.new(name)
    nv, nf = len(verts), len(faces)
    k = faces.shape[1]
    me.vertices.add(nv)
    me.vertices.foreach_set("co", np.ascontiguousarray(verts, dtype=np.float32).ravel())
    me.loops.add(nf * k)
    me.loops.foreach_set("vertex_index", np.ascontiguousarray(faces, dtype=np.int32).ravel())
    me.polygons.add(nf)
    me.polygons.foreach_set("loop_start", np.arange(0, nf * k, k, dtype=np.int32))
    me.polygons.foreach_set("loop_total", np.full(nf, k, dtype=np.int32))
    me.polygons.foreach_set("use_smooth", np.full(nf, smooth, dtype=bool))
    me.update(calc_edges=True)
    return me


def _link(obj: bpy.types.Object, coll: bpy.types.Collection = None) -> bpy.types.Object:
    (coll or bpy.context.scene.collection).objects.link(obj)
    return obj


# -- materials --------------------------------------------------------------

def _node(nt, kind: str, **inputs):
    n = nt.nodes.new(kind)
    for k, v in inputs.items():
        n.inputs[k].default_value = v
    return n


def _math(nt, op: str, a, b=None, c=None, clamp: bool = False):
    """A Math node on sockets or constants; returns its output socket."""
    n = nt.nodes.new("ShaderNodeMath")
    n.operation = op
    n.use_clamp = clamp
    for i, v in enumerate((a, b, c)):
        if v is None:
            continue
        if isinstance(v, (int, float)):
            n.inputs[i].default_value = v
        else:
            nt.links.new(v, n.inputs[i])
    return n.outputs[0]


def _noise(nt, coord, scale: float, detail: float = 2.0, rough: float = 0.5):
    n = nt.nodes.new("ShaderNodeTexNoise")
    n.noise_dimensions = "3D"
    n.inputs["Scale"].default_value = scale
    n.inputs["Detail"].default_value = detail
    n.inputs["Roughness"].default_value = rough
    nt.links.new(coord, n.inputs["Vector"])
    return n.outputs["Fac"]


def _scale_color(nt, color_socket, gain_socket):
    m = nt.nodes.new("ShaderNodeVectorMath")
    m.operation = "SCALE"
    nt.links.new(color_socket, m.inputs[0])
    nt.links.new(gain_socket, m.inputs["Scale"])
    return m.outputs["Vector"]


def _surface(nt, spec: Dict[str, Any], albedo, height, bump_strength: float, bump_distance: float):
    """Diffuse BSDF with bump, plus the analytic sky ambient unless the sky is a real light."""
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    bsdf = nt.nodes.new("ShaderNodeBsdfDiffuse")
    nt.links.new(albedo, bsdf.inputs["Color"])
    if bump_strength > 0:
        bump = nt.nodes.new("ShaderNodeBump")
        bump.inputs["Strength"].default_value = bump_strength
        bump.inputs["Distance"].default_value = bump_distance
        nt.links.new(height, bump.inputs["Height"])
        nt.links.new(bump.outputs["Normal"], bsdf.inputs["Normal"])
    shader = bsdf.outputs["BSDF"]
    f = spec["sky"]["ambient_fraction"]
    if not spec["sky"]["occlusion"] and f > 0:
        # radiance of a Lambertian surface under a uniform, unoccluded sky: albedo * L * (1 + n_z) / 2
        geo = nt.nodes.new("ShaderNodeNewGeometry")
        sep = nt.nodes.new("ShaderNodeSeparateXYZ")
        nt.links.new(geo.outputs["Normal"], sep.inputs[0])
        view = _math(nt, "MULTIPLY_ADD", sep.outputs["Z"], 0.5, 0.5)
        sky = np.array(spec["sky"]["color"], dtype=np.float64)
        sky = sky / (float(0.2126 * sky[0] + 0.7152 * sky[1] + 0.0722 * sky[2]) or 1.0)
        tint = nt.nodes.new("ShaderNodeMixRGB")
        tint.blend_type = "MULTIPLY"
        tint.inputs["Fac"].default_value = 1.0
        tint.inputs["Color2"].default_value = tuple((sky * f * SUN_IRRADIANCE / math.pi).tolist()) + (1.0,)
        nt.links.new(albedo, tint.inputs["Color1"])
        em = nt.nodes.new("ShaderNodeEmission")
        nt.links.new(_scale_color(nt, tint.outputs["Color"], view), em.inputs["Color"])
        em.inputs["Strength"].default_value = 1.0
        add = nt.nodes.new("ShaderNodeAddShader")
        nt.links.new(shader, add.inputs[0])
        nt.links.new(em.outputs["Emission"], add.inputs[1])
        shader = add.outputs["Shader"]
    nt.links.new(shader, out.inputs["Surface"])


def _new_material(name: str):
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    mat.cycles.sample_as_light = False  # the ambient emission must not become a light source
    mat.node_tree.nodes.clear()
    return mat, mat.node_tree


def soil_material(spec: Dict[str, Any]) -> bpy.types.Material:
    """Mars soil: per-vertex albedo (albedo.py, 20 m .. 0.5 m) times a decimetre noise and a
    centimetre noise that also drives the bump (the texture stereo matching sees at 1-10 m)."""
    s = spec["soil"]
    rng = stream(spec["seed"], "soil-material")
    mat, nt = _new_material("soil")
    attr = nt.nodes.new("ShaderNodeAttribute")
    attr.attribute_type = "GEOMETRY"
    attr.attribute_name = "albedo"
    tc = nt.nodes.new("ShaderNodeTexCoord")
    mp = nt.nodes.new("ShaderNodeMapping")
    mp.inputs["Location"].default_value = tuple(rng.uniform(-500, 500, 3))
    nt.links.new(tc.outputs["Object"], mp.inputs["Vector"])
    fine = _noise(nt, mp.outputs["Vector"], 1 / 0.03, 2.0, 0.62)  # 3 cm .. 8 mm
    small = _noise(nt, mp.outputs["Vector"], 1 / 0.35, 2.0, 0.6)  # 35 cm .. 9 cm
    k = 1.1 * s["texture_detail"]
    ks = 3.3 * s["albedo_variation"]
    gain = _math(nt, "MULTIPLY", _math(nt, "MULTIPLY_ADD", fine, k, 1.0 - 0.5 * k),
                 _math(nt, "MULTIPLY_ADD", small, ks, 1.0 - 0.5 * ks))
    gain = _math(nt, "MAXIMUM", gain, 0.05)
    albedo = _scale_color(nt, attr.outputs["Color"], gain)
    _surface(nt, spec, albedo, fine, s["bump_strength"], 0.003)
    return mat


def rock_material(spec: Dict[str, Any]) -> bpy.types.Material:
    r = spec["rocks"]
    mat, nt = _new_material("rock")
    tc = nt.nodes.new("ShaderNodeTexCoord")
    oi = nt.nodes.new("ShaderNodeObjectInfo")
    attr = nt.nodes.new("ShaderNodeAttribute")
    attr.attribute_type = "INSTANCER"
    attr.attribute_name = "tint"
    # per-instance offset of the texture so that instances of one prototype differ
    co_add = nt.nodes.new("ShaderNodeVectorMath")
    co_add.operation = "ADD"
    nt.links.new(tc.outputs["Object"], co_add.inputs[0])
    rnd = _math(nt, "MULTIPLY", oi.outputs["Random"], 1000.0)
    comb = nt.nodes.new("ShaderNodeCombineXYZ")
    for i in range(3):
        nt.links.new(rnd, comb.inputs[i])
    nt.links.new(comb.outputs["Vector"], co_add.inputs[1])
    n1 = _noise(nt, co_add.outputs["Vector"], 4.0, 4.0, 0.6)
    g = _math(nt, "MULTIPLY", _math(nt, "MULTIPLY_ADD", n1, 1.2, 0.4), attr.outputs["Fac"])
    base = nt.nodes.new("ShaderNodeRGB")
    base.outputs[0].default_value = tuple(r["color"]) + (1.0,)
    albedo = _scale_color(nt, base.outputs[0], g)
    _surface(nt, spec, albedo, n1, 0.4, 0.01)
    return mat


def set_vertex_colors(me: bpy.types.Mesh, name: str, rgb: np.ndarray) -> None:
    a = me.color_attributes.new(name, "FLOAT_COLOR", "POINT")
    rgba = np.ones((len(rgb), 4), dtype=np.float32)
    rgba[:, :3] = rgb
    a.data.foreach_set("color", rgba.ravel())


# -- rocks -------------------------------------------------------------------

def _instancer_tree(name: str, coll: bpy.types.Collection) -> bpy.types.NodeTree:
    ng = bpy.data.node_groups.new(name, "GeometryNodeTree")
    ng.inputs.new("NodeSocketGeometry", "Geometry")
    ng.outputs.new("NodeSocketGeometry", "Geometry")
    gin = ng.nodes.new("NodeGroupInput")
    gout = ng.nodes.new("NodeGroupOutput")
    iop = ng.nodes.new("GeometryNodeInstanceOnPoints")
    ci = ng.nodes.new("GeometryNodeCollectionInfo")
    ci.transform_space = "ORIGINAL"
    ci.inputs["Collection"].default_value = coll
    ci.inputs["Separate Children"].default_value = True
    ci.inputs["Reset Children"].default_value = True

    def attr(aname: str, dtype: str):
        n = ng.nodes.new("GeometryNodeInputNamedAttribute")
        n.data_type = dtype
        n.inputs["Name"].default_value = aname
        return [o for o in n.outputs if o.enabled][0]

    ng.links.new(gin.outputs[0], iop.inputs["Points"])
    ng.links.new(ci.outputs["Geometry"], iop.inputs["Instance"])
    iop.inputs["Pick Instance"].default_value = True
    ng.links.new(attr("proto", "INT"), iop.inputs["Instance Index"])
    ng.links.new(attr("rot", "FLOAT_VECTOR"), iop.inputs["Rotation"])
    ng.links.new(attr("scl", "FLOAT_VECTOR"), iop.inputs["Scale"])
    ng.links.new(iop.outputs["Instances"], gout.inputs[0])
    return ng


def add_rock_population(name: str, pos: np.ndarray, rot: np.ndarray, scl: np.ndarray, proto: np.ndarray,
                        tint: np.ndarray, protos: List[Tuple[np.ndarray, np.ndarray]], mat: bpy.types.Material,
                        smooth: bool) -> bpy.types.Object:
    coll = bpy.data.collections.new(name + "_protos")  # not linked to the scene: only instanced
    for i, (v, f) in enumerate(protos):
        me = mesh_from_arrays("%s_%03d" % (name, i), v, f, smooth=smooth)
        me.materials.append(mat)
        coll.objects.link(bpy.data.objects.new("%s_%03d" % (name, i), me))
    me = bpy.data.meshes.new(name + "_points")
    n = len(pos)
    me.vertices.add(n)
    me.vertices.foreach_set("co", np.ascontiguousarray(pos, dtype=np.float32).ravel())
    for aname, dtype, val, field in (("rot", "FLOAT_VECTOR", rot, "vector"), ("scl", "FLOAT_VECTOR", scl, "vector"),
                                     ("proto", "INT", proto, "value"), ("tint", "FLOAT", tint, "value")):
        a = me.attributes.new(aname, dtype, "POINT")
        a.data.foreach_set(field, np.ascontiguousarray(val, dtype=np.int32 if dtype == "INT" else np.float32).ravel())
    me.update()
    obj = _link(bpy.data.objects.new(name, me))
    mod = obj.modifiers.new("instances", "NODES")
    mod.node_group = _instancer_tree(name + "_instancer", coll)
    return obj


# -- light, sky, cameras ----------------------------------------------------------

SUN_IRRADIANCE = math.pi  # W/m^2: a white Lambertian surface facing the sun has radiance 1


def sun_direction(elevation_deg: float, azimuth_deg: float) -> np.ndarray:
    """Unit vector towards the sun in W (azimuth clockwise from north)."""
    el, az = math.radians(elevation_deg), math.radians(azimuth_deg)
    return np.array([math.sin(az) * math.cos(el), math.cos(az) * math.cos(el), math.sin(el)])


def add_sun(spec: Dict[str, Any]) -> bpy.types.Object:
    ld = bpy.data.lights.new("sun", "SUN")
    ld.energy = SUN_IRRADIANCE
    ld.angle = math.radians(spec["sun"]["angular_diameter_deg"])
    ld.cycles.cast_shadow = True
    return _link(bpy.data.objects.new("sun", ld))


def point_sun(sun: bpy.types.Object, elevation_deg: float, azimuth_deg: float) -> None:
    d = Vector(sun_direction(elevation_deg, azimuth_deg).tolist())
    sun.rotation_mode = "QUATERNION"
    sun.rotation_quaternion = d.to_track_quat("Z", "Y")  # the light shines along its -z


def add_sky(spec: Dict[str, Any]) -> None:
    w = bpy.data.worlds.new("mars_sky")
    bpy.context.scene.world = w
    w.use_nodes = True
    bg = w.node_tree.nodes["Background"]
    c = np.array(spec["sky"]["color"], dtype=np.float64)
    lum = float(0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]) or 1.0
    bg.inputs["Color"].default_value = tuple((c / lum).tolist()) + (1.0,)
    # uniform sky of radiance L gives pi * L on a horizontal surface
    bg.inputs["Strength"].default_value = spec["sky"]["ambient_fraction"] * SUN_IRRADIANCE / math.pi
    if not spec["sky"]["occlusion"]:
        # seen by camera rays only; its light is the analytic ambient term of the materials
        w.cycles.sampling_method = "NONE"
        vis = w.cycles_visibility
        vis.diffuse = vis.glossy = vis.transmission = vis.scatter = False


def add_rover_camera(spec: Dict[str, Any]) -> bpy.types.Object:
    c = spec["camera"]
    cd = bpy.data.cameras.new("rover_cam")
    cd.type = "PERSP"
    cd.sensor_fit = "HORIZONTAL"
    cd.sensor_width = 36.0
    cd.lens_unit = "FOV"
    cd.angle = math.radians(c["hfov_deg"])
    cd.shift_x = cd.shift_y = 0.0
    cd.clip_start = 0.05
    cd.clip_end = 5000.0
    cd.stereo.convergence_mode = "PARALLEL"
    cd.stereo.interocular_distance = c["baseline_m"]
    cd.stereo.pivot = "LEFT"
    return _link(bpy.data.objects.new("rover_cam", cd))


def add_ortho_camera(spec: Dict[str, Any], z_top: float) -> bpy.types.Object:
    t = spec["terrain"]
    cd = bpy.data.cameras.new("ortho_cam")
    cd.type = "ORTHO"
    cd.sensor_fit = "HORIZONTAL"
    cd.ortho_scale = t["size_x_m"]
    cd.clip_start = 0.1
    cd.clip_end = z_top + 1000.0
    obj = _link(bpy.data.objects.new("ortho_cam", cd))
    obj.matrix_world = Matrix.Translation((0.0, 0.0, z_top))
    return obj


def set_matrix(obj: bpy.types.Object, m: np.ndarray) -> None:
    obj.matrix_world = Matrix([list(map(float, row)) for row in m])

"""ALPER scene generator: pure-numpy maths (spec, terrain, rocks, trajectory,
drift, camera, images, exr, writer) and a thin bpy layer (scene_build,
render) used only inside Blender."""
__version__ = "0.2.0"

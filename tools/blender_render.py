"""Render a USD shot in Blender (the ``bpy`` wheel) with Cycles: the reference USD client.

Run with the Python that has ``bpy`` (its own venv, ``.venv-blender``: ``bpy`` 4.5 pins
numpy < 2, which the project's venv does not share)::

    .venv-blender/bin/python tools/blender_render.py SHOT.usda --out blender.exr --res 96 96 --spp 16

Blender's USD importer reads the stage as any studio user's Blender would: meshes, the
camera, the first DomeLight as the World's background (oriented as UsdLux and Hydra
Storm read a lat-long texture for this Y-up shot: the background pixels agree with
``usd-brdf render``'s), and each Material's universal UsdPreviewSurface as a Principled
BSDF (``import_usd_preview``). Meshes with no Material get the 0.18 grey diffuse that
``usd-brdf render`` gives them. ``--distribution GGX`` swaps the Principled BSDF's
default Multiscatter GGX for the single-scattering GGX lobe the UsdPreviewSurface spec
defines (Blender's multiscatter adds the energy of inter-reflections between microfacets,
8 to 10% more light from the published silk). Cycles renders on the CPU,
no denoising, a 1-pixel box filter and the path length given, like ``usd-brdf render``.
The EXR holds Blender's scene-linear radiance, which with Blender's default colour
management is Linear Rec.709 (the ``Linear Rec.709`` space of its OCIO config); the view
transform is not applied to EXR output. Prints one JSON line: what was imported (the
Principled inputs of each material, the camera, the World) so a caller can check the
importer read what it meant.
"""

from __future__ import annotations

import argparse
import json
import sys


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("scene")
    p.add_argument("--out", required=True, help="the EXR to write (scene-linear, Linear Rec.709)")
    p.add_argument("--res", nargs=2, type=int, default=(96, 96), metavar=("W", "H"))
    p.add_argument("--spp", type=int, default=16)
    p.add_argument("--max-depth", type=int, default=8)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=0, help="CPU threads (0: all)")
    p.add_argument("--distribution", choices=("importer", "GGX"), default="importer",
                   help="the Principled BSDF's microfacet distribution: as the importer leaves it (Blender's "
                        "default, Multiscatter GGX) or GGX, the single-scattering lobe UsdPreviewSurface specifies")
    args = p.parse_args(argv)

    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    # The importer turns the first DomeLight into the scene's World, which must exist first.
    bpy.context.scene.world = bpy.data.worlds.new("World")
    result = bpy.ops.wm.usd_import(filepath=args.scene, import_cameras=True, import_lights=True,
                                   import_materials=True, import_usd_preview=True, create_world_material=True,
                                   import_subdiv=False, mtl_purpose="MTL_FULL")
    if "FINISHED" not in result:
        print(f"blender_render: {args.scene}: the USD import failed: {result}", file=sys.stderr)
        return 3
    scene = bpy.context.scene
    cameras = [o for o in scene.objects if o.type == "CAMERA"]
    if not cameras:
        print(f"blender_render: {args.scene}: no camera imported", file=sys.stderr)
        return 3
    scene.camera = cameras[0]
    _default_surfaces(bpy, scene)
    if args.distribution != "importer":
        for mat in bpy.data.materials:
            for node in (mat.node_tree.nodes if mat.use_nodes and mat.node_tree else ()):
                if node.type == "BSDF_PRINCIPLED":
                    node.distribution = args.distribution
    _settings(scene, args)
    bpy.ops.render.render(write_still=True)
    print(json.dumps({"out": args.out, "camera": cameras[0].name, "materials": _materials(bpy),
                      "world": _world(scene)}))
    return 0


def _settings(scene, args) -> None:
    scene.render.engine = "CYCLES"
    cycles = scene.cycles
    cycles.device = "CPU"
    cycles.samples = args.spp
    cycles.use_adaptive_sampling = False
    cycles.use_denoising = False
    cycles.seed = args.seed
    cycles.max_bounces = args.max_depth
    for name in ("diffuse_bounces", "glossy_bounces", "transmission_bounces", "transparent_max_bounces"):
        setattr(cycles, name, args.max_depth)
    cycles.sample_clamp_direct = 0.0
    cycles.sample_clamp_indirect = 0.0      # no firefly clamp: an unbiased estimate, like usd-brdf render
    cycles.caustics_reflective = True
    cycles.blur_glossy = 0.0
    if scene.world is not None:
        scene.world.cycles.sampling_method = "MANUAL"
        scene.world.cycles.sample_map_resolution = 512   # the dome's importance map: sampling only, not the look
    cycles.pixel_filter_type = "BOX"
    cycles.filter_width = 1.0
    scene.render.resolution_x, scene.render.resolution_y = args.res
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = False
    if args.threads:
        scene.render.threads_mode = "FIXED"
        scene.render.threads = args.threads
    image = scene.render.image_settings
    image.file_format = "OPEN_EXR"
    image.color_depth = "32"
    image.exr_codec = "ZIP"
    scene.render.filepath = args.out
    scene.render.use_file_extension = False


def _default_surfaces(bpy, scene) -> None:
    """Meshes with no bound Material get the UsdPreviewSurface spec's default look that
    ``usd-brdf render`` gives them (a 0.18 grey diffuse), not Blender's 0.8 grey."""
    grey = None
    for obj in scene.objects:
        if obj.type == "MESH" and not any(slot.material for slot in obj.material_slots):
            if grey is None:
                grey = bpy.data.materials.new("usd_default_grey")
                grey.use_nodes = True
                nodes = grey.node_tree.nodes
                nodes.clear()
                diffuse = nodes.new("ShaderNodeBsdfDiffuse")
                diffuse.inputs["Color"].default_value = (0.18, 0.18, 0.18, 1.0)
                diffuse.inputs["Roughness"].default_value = 0.0
                out = nodes.new("ShaderNodeOutputMaterial")
                grey.node_tree.links.new(diffuse.outputs["BSDF"], out.inputs["Surface"])
            obj.data.materials.append(grey)


def _materials(bpy) -> dict:
    """Each imported material's Principled BSDF inputs (unconnected values)."""
    out = {}
    for mat in bpy.data.materials:
        if not (mat.use_nodes and mat.node_tree):
            continue
        for node in mat.node_tree.nodes:
            if node.type == "BSDF_PRINCIPLED":
                out[mat.name] = {s.name: _value(s) for s in node.inputs
                                 if s.name in ("Base Color", "Metallic", "Roughness", "IOR", "Specular Tint",
                                               "Specular IOR Level", "Coat Weight")}
    return out


def _world(scene) -> dict:
    world = scene.world
    if world is None or not world.use_nodes:
        return {}
    nodes = {n.type for n in world.node_tree.nodes}
    images = [n.image.filepath for n in world.node_tree.nodes if n.type == "TEX_ENVIRONMENT" and n.image]
    rotation = [list(n.inputs["Rotation"].default_value) for n in world.node_tree.nodes if n.type == "MAPPING"]
    return {"nodes": sorted(nodes), "images": images, "mapping_rotation": rotation}


def _value(socket):
    v = socket.default_value
    try:
        return [float(c) for c in v]
    except TypeError:
        return float(v)


if __name__ == "__main__":
    sys.exit(main())

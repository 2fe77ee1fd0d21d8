"""Headless test of the flipsim Blender add-on (blender/flipsim_blender):

    FLIPSIM=build/flipsim blender -b --factory-startup --python-exit-code 1 \
        --python tests/clients/blender_addon_test.py

Enables the add-on from the repository, builds a dam break from two cubes (a domain and a
liquid column exported as a mesh), bakes 12 frames at resolution 24 with the surface and the
particles, checks where the surface lands at frames 0 and 12, renders frame 12 with Cycles
to $FLIPSIM_RENDER_OUT (default /tmp/flipsim_blender_test.png) and frees the cache.
Any failure raises, so Blender exits with status 1.
"""
import os
import shutil
import sys
import tempfile
import time

import addon_utils
import bpy
import numpy as np
from mathutils import Vector

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
RENDER_OUT = os.environ.get("FLIPSIM_RENDER_OUT", "/tmp/flipsim_blender_test.png")

# Blender metres. The column is 0.3 m wide and 0.45 m high at the x_min wall of a 1.2 m tank:
# at frame 12 (0.5 s at 24 fps) the front has crossed the tank and runs up the far wall,
# still below the column's first height (measured 0.37 m at this resolution).
DOMAIN = (Vector((-0.6, -0.4, 0.0)), Vector((0.6, 0.4, 0.6)))
LIQUID = (Vector((-0.6, -0.4, 0.0)), Vector((-0.3, 0.4, 0.45)))
RESOLUTION = 24
DX = 1.2 / RESOLUTION
FRAMES = 12


def check(ok, what):
    if not ok:
        raise AssertionError(what)
    print("blender_addon_test: ok:", what)


def enable_addon():
    sys.dont_write_bytecode = True  # no __pycache__ in the source tree
    sys.path.insert(0, os.path.join(REPO, "blender"))

    def fail(e):
        raise e
    addon_utils.enable("flipsim_blender", default_set=True, handle_error=fail)
    check(hasattr(bpy.types.Object, "flipsim") and hasattr(bpy.ops.flipsim, "bake"), "add-on enabled")


def box(name, lo, hi):
    bpy.ops.mesh.primitive_cube_add(size=1, location=(lo + hi) / 2)
    obj = bpy.context.active_object
    obj.name = name
    obj.scale = hi - lo
    return obj


def world_points(obj):
    me = obj.data
    co = np.empty(len(me.vertices) * 3, dtype=np.float64)
    me.vertices.foreach_get("co", co)
    m = np.array(obj.matrix_world)
    return co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]


def inside(pts, lo, hi, tol):
    return bool(np.all(pts >= np.array(lo) - tol) and np.all(pts <= np.array(hi) + tol))


def build_scene(cache_dir):
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 0, FRAMES
    scene.render.fps, scene.render.fps_base = 24, 1.0
    domain = box("Domain", *DOMAIN)
    d = domain.flipsim
    d.role = "DOMAIN"
    d.resolution = RESOLUTION
    d.cache_directory = cache_dir
    d.load_particles = True
    liquid = box("Liquid", *LIQUID)
    p = liquid.flipsim
    p.role = "LIQUID"
    p.export_as = "MESH"  # the general path (an OBJ file), not the exact box shortcut
    p.use_color = True
    p.color = (0.1, 0.45, 0.8)
    check(domain.hide_render and liquid.display_type == "WIRE", "domain and liquid are helpers (wire, not rendered)")
    return scene, domain


def check_results(scene, domain):
    surface = bpy.data.objects.get("flipsim_surface")
    check(surface is not None and surface is domain.flipsim.surface_object, "object flipsim_surface exists")
    particles = bpy.data.objects.get("flipsim_particles")
    check(particles is not None, "object flipsim_particles exists")

    scene.frame_set(0)
    pts = world_points(surface)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    print("blender_addon_test: frame 0 surface: %d vertices, %s .. %s" % (len(pts), lo.round(3), hi.round(3)))
    # The axes came back right (Y-up -> Z-up, not mirrored): frame 0 is the column itself.
    check(len(pts) > 0 and np.all(np.abs(lo - np.array(LIQUID[0])) < 1.5 * DX)
          and np.all(np.abs(hi - np.array(LIQUID[1])) < 1.5 * DX), "frame 0 surface is the liquid column")

    scene.frame_set(FRAMES)
    me = surface.data
    pts = world_points(surface)
    top = float(pts[:, 2].max()) if len(pts) else float("nan")
    print("blender_addon_test: frame %d surface: %d vertices, %d triangles, top z %.3f m"
          % (FRAMES, len(pts), len(me.polygons), top))
    check(len(pts) > 0 and len(me.polygons) > 0, "frame %d surface has vertices and faces" % FRAMES)
    check(inside(pts, DOMAIN[0], DOMAIN[1], 1e-4), "surface vertices lie inside the domain")
    check(top < LIQUID[1].z, "surface top %.3f m is below the liquid's start height %.2f m" % (top, LIQUID[1].z))
    check(float(pts[:, 0].max()) > 0.3, "the liquid has crossed the tank")
    check("Col" in me.color_attributes, "vertex colours 'Col' loaded")
    col = np.empty(len(me.vertices) * 4, dtype=np.float32)
    me.color_attributes["Col"].data.foreach_get("color", col)
    check(abs(col[2::4].mean() - 0.6038) < 0.02, "vertex colour is the liquid's blue (linear 0.604)")

    ppts = world_points(particles)
    print("blender_addon_test: frame %d particles: %d" % (FRAMES, len(ppts)))
    check(len(ppts) > 0 and len(particles.data.polygons) == 0, "particles are a vertex-only mesh")
    check(inside(ppts, DOMAIN[0], DOMAIN[1], 1e-4), "particles lie inside the domain")
    check("velocity" in particles.data.attributes, "particle velocities loaded")
    return surface


def material(name, color, **inputs):
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = color
    for k, v in inputs.items():
        bsdf.inputs[k].default_value = v
    return mat, bsdf


def look_at(obj, target):
    obj.rotation_euler = (Vector(target) - obj.location).to_track_quat("-Z", "Y").to_euler()


def render(scene, surface):
    # Water: clear glass tinted by the vertex colours the liquid's colour gave the surface.
    # Shadow rays pass through it (a Transparent BSDF for them): Cycles' glass casts black
    # shadows otherwise, and at 8 samples the caustics that should light them are only noise.
    water, bsdf = material("test_water", (1, 1, 1, 1), Transmission=1.0, Roughness=0.02, IOR=1.333)
    nodes, links = water.node_tree.nodes, water.node_tree.links
    attr = nodes.new("ShaderNodeAttribute")
    attr.attribute_name = "Col"
    tint = nodes.new("ShaderNodeMixRGB")  # halfway to white: a light tint, not a dark filter
    tint.inputs["Fac"].default_value = 0.4
    tint.inputs["Color2"].default_value = (1, 1, 1, 1)
    links.new(attr.outputs["Color"], tint.inputs["Color1"])
    links.new(tint.outputs["Color"], bsdf.inputs["Base Color"])
    path = nodes.new("ShaderNodeLightPath")
    clear = nodes.new("ShaderNodeBsdfTransparent")
    links.new(tint.outputs["Color"], clear.inputs["Color"])
    mix = nodes.new("ShaderNodeMixShader")
    links.new(path.outputs["Is Shadow Ray"], mix.inputs["Fac"])
    links.new(bsdf.outputs["BSDF"], mix.inputs[1])
    links.new(clear.outputs["BSDF"], mix.inputs[2])
    links.new(mix.outputs["Shader"], nodes["Material Output"].inputs["Surface"])
    surface.data.materials.clear()
    surface.data.materials.append(water)

    # A checker floor to see the refraction through, and the tank's edges.
    bpy.ops.mesh.primitive_plane_add(size=8, location=(0, 0, -0.002))
    floor = bpy.context.active_object
    fmat, fbsdf = material("test_floor", (0.8, 0.8, 0.8, 1), Roughness=0.6)
    checker = fmat.node_tree.nodes.new("ShaderNodeTexChecker")
    checker.inputs["Scale"].default_value = 48.0
    checker.inputs["Color1"].default_value = (0.85, 0.85, 0.82, 1)
    checker.inputs["Color2"].default_value = (0.45, 0.47, 0.5, 1)
    fmat.node_tree.links.new(checker.outputs["Color"], fbsdf.inputs["Base Color"])
    floor.data.materials.append(fmat)
    frame = box("TankFrame", *DOMAIN)
    mod = frame.modifiers.new("edges", "WIREFRAME")
    mod.thickness = 0.012
    frame.data.materials.append(material("test_frame", (0.05, 0.05, 0.06, 1), Metallic=0.8, Roughness=0.3)[0])

    cam_data = bpy.data.cameras.new("Camera")
    cam_data.lens = 30
    cam = bpy.data.objects.new("Camera", cam_data)
    scene.collection.objects.link(cam)
    cam.location = (0.75, -1.85, 0.85)
    look_at(cam, (0.0, 0.0, 0.16))
    scene.camera = cam
    sun_data = bpy.data.lights.new("Sun", "SUN")
    sun_data.energy = 3.5
    sun_data.angle = 0.1
    sun = bpy.data.objects.new("Sun", sun_data)
    sun.rotation_euler = (0.75, 0.2, 0.9)
    scene.collection.objects.link(sun)
    world = bpy.data.worlds.new("World")
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.55, 0.62, 0.72, 1)
    scene.world = world

    r = scene.render
    r.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 16
    scene.cycles.use_denoising = False  # Debian's Blender has no OpenImageDenoise
    scene.cycles.max_bounces = 12
    scene.cycles.transmission_bounces = 12
    scene.cycles.caustics_reflective = scene.cycles.caustics_refractive = False
    scene.cycles.blur_glossy = 1.0
    r.resolution_x, r.resolution_y, r.resolution_percentage = 480, 270, 100
    r.image_settings.file_format = "PNG"
    r.image_settings.color_mode = "RGB"
    r.filepath = RENDER_OUT
    scene.frame_set(FRAMES)
    t0 = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    print("blender_addon_test: rendered frame %d to %s in %.1f s" % (FRAMES, RENDER_OUT, time.perf_counter() - t0))
    check(os.path.getsize(RENDER_OUT) > 10000, "render written")
    img = bpy.data.images.load(RENDER_OUT)
    px = np.empty(img.size[0] * img.size[1] * img.channels, dtype=np.float32)
    img.pixels.foreach_get(px)
    check(float(px.std()) > 0.05, "render is not blank")


def main():
    if not os.path.isfile(os.environ.get("FLIPSIM", "")) and not shutil.which("flipsim"):
        raise AssertionError("set FLIPSIM to the flipsim program")
    bpy.ops.wm.read_factory_settings(use_empty=True)  # before enabling: it resets the add-ons
    enable_addon()
    cache_dir = tempfile.mkdtemp(prefix="flipsim_blender_test_")
    scene, domain = build_scene(cache_dir)
    t0 = time.perf_counter()
    result = bpy.ops.flipsim.bake()
    wall = time.perf_counter() - t0
    print("blender_addon_test: bake of %d frames at resolution %d took %.2f s (wall, export to load)"
          % (FRAMES, RESOLUTION, wall))
    check(result == {"FINISHED"}, "bake finished")
    check(os.path.isfile(os.path.join(cache_dir, "surface", "frame_%04d.ply" % FRAMES)), "surface frames written")
    surface = check_results(scene, domain)
    render(scene, surface)
    check(bpy.ops.flipsim.free() == {"FINISHED"}, "free finished")
    check(not os.path.exists(cache_dir), "free deleted the cache")
    check(len(surface.data.vertices) == 0, "free emptied the surface mesh")
    print("blender_addon_test: all checks passed")


main()

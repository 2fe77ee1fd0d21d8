"""Renders one flipsim surface mesh with Blender, headless:

    blender -b --python scripts/render_surface.py -- SURFACE.ply OUT.png [--samples N]

The scene: the mesh (flipsim is y-up, Blender z-up: rotated +90 degrees about x), a glossy
water-blue material, the domain's floor and two back walls, a sun and a sky, a camera from a
three-quarter view that frames the unit domain. Cycles on the CPU, so no display is needed."""
import math
import sys

import bpy

args = sys.argv[sys.argv.index("--") + 1:]
ply, png = args[0], args[1]
samples = int(args[args.index("--samples") + 1]) if "--samples" in args else 48

bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
bpy.ops.import_mesh.ply(filepath=ply)
liquid = bpy.context.selected_objects[0]
liquid.rotation_euler = (math.pi / 2, 0, 0)
bpy.ops.object.shade_smooth()

def material(name, color, roughness, transmission=0.0):
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    b = m.node_tree.nodes["Principled BSDF"]
    b.inputs["Base Color"].default_value = (*color, 1)
    b.inputs["Roughness"].default_value = roughness
    b.inputs["Transmission"].default_value = transmission
    b.inputs["IOR"].default_value = 1.33
    return m

liquid.data.materials.append(material("water", (0.12, 0.38, 0.75), 0.08, 0.3))
# The tank: floor (z = 0) and the walls at x = 0 and y = 0 of the unit domain (sim z -> -y).
tank = material("tank", (0.8, 0.8, 0.78), 0.6)
for loc, rot in [((0.5, -0.5, 0), (0, 0, 0)), ((0, -0.5, 0.5), (0, math.pi / 2, 0)), ((0.5, 0, 0.5), (math.pi / 2, 0, 0))]:
    bpy.ops.mesh.primitive_plane_add(size=1, location=loc, rotation=rot)
    bpy.context.object.data.materials.append(tank)

bpy.ops.object.light_add(type="SUN", rotation=(math.radians(40), math.radians(10), math.radians(-30)))
bpy.context.object.data.energy = 3.0
bpy.context.object.data.angle = math.radians(8)  # soft shadows
world = bpy.data.worlds.new("sky")
world.use_nodes = True
world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.55, 0.7, 0.9, 1)
world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.8
scene.world = world

bpy.ops.object.camera_add(location=(2.3, -2.6, 1.6))
cam = bpy.context.object
target = bpy.data.objects.new("target", None)
target.location = (0.5, -0.5, 0.3)
scene.collection.objects.link(target)
track = cam.constraints.new("TRACK_TO")
track.target = target
track.track_axis = "TRACK_NEGATIVE_Z"
track.up_axis = "UP_Y"
cam.data.lens = 38
scene.camera = cam

scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = samples
scene.cycles.use_denoising = False  # Debian's Blender has no OpenImageDenoise
scene.render.resolution_x, scene.render.resolution_y = 960, 540
scene.render.film_transparent = False
scene.render.image_settings.file_format = "PNG"
scene.render.filepath = png
bpy.ops.render.render(write_still=True)
print("rendered", png)

"""Blender (headless: blender -b --python-exit-code 1 --python blender_check.py -- OUT_DIR):
imports frame 1's surface mesh and its VDB as a volume object and checks the vertex count and
bounding box against the files themselves."""
import json
import os
import sys

import bpy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from plyinfo import ply_info  # noqa: E402

out = sys.argv[sys.argv.index("--") + 1]
ply = os.path.join(out, "surface", "frame_0001.ply")
vdb = os.path.join(out, "vdb", "frame_0001.vdb")
expect = ply_info(ply)
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_mesh.ply(filepath=ply)
obj = bpy.context.selected_objects[0]
me = obj.data
print("blender: mesh %s: %d vertices, %d faces (file: %d, %d)" % (obj.name, len(me.vertices), len(me.polygons), expect["vertices"], expect["faces"]))
# Blender merges nothing on import, so every vertex and triangle arrives.
assert len(me.vertices) == expect["vertices"], "vertex count"
assert len(me.polygons) == expect["faces"], "face count"
lo = [min(v.co[a] for v in me.vertices) for a in range(3)]
hi = [max(v.co[a] for v in me.vertices) for a in range(3)]
print("blender: mesh bounds %s .. %s" % (lo, hi))
for a in range(3):
    assert abs(lo[a] - expect["min"][a]) < 1e-5 and abs(hi[a] - expect["max"][a]) < 1e-5, "bounding box"
scene = json.load(open(os.path.join(out, "scene.json")))
colored = "color" in scene["output"]["particle_attributes"]
if colored:
    # The PLY's uchar red green blue arrive as the mesh's vertex colours.
    attrs = {a.name: a for a in me.color_attributes} if hasattr(me, "color_attributes") else {}
    assert attrs, "no vertex colours imported"
    col = next(iter(attrs.values()))
    rgb = [sum(c.color[k] for c in col.data) / len(col.data) for k in range(3)]
    print("blender: vertex colours '%s' on %s, mean %s" % (col.name, col.domain, [round(x, 3) for x in rgb]))
    assert len(col.data) in (len(me.vertices), len(me.loops)), "one colour a vertex (or corner)"

bpy.ops.object.volume_import(filepath=vdb, align="WORLD", location=(0, 0, 0))
vol = bpy.context.active_object
assert vol.type == "VOLUME", vol.type
vol.data.grids.load()
names = sorted(g.name for g in vol.data.grids)
print("blender: volume %s grids %s" % (vol.name, names))
assert names == (["color", "surface", "surface_tracked", "v"] if colored else ["surface", "surface_tracked", "v"]), names
bpy.context.view_layer.update()
corners = [vol.matrix_world @ __import__("mathutils").Vector(c) for c in vol.bound_box]
vlo = [min(c[a] for c in corners) for a in range(3)]
vhi = [max(c[a] for c in corners) for a in range(3)]
print("blender: volume bounds %s .. %s" % (vlo, vhi))
# Blender bounds a volume by its grids' leaf nodes (8 voxels): the velocity grid's, of voxel dx,
# reach furthest, so the bounds enclose the mesh and lie within one leaf and a voxel of it.
dx = (scene["domain"]["max"][0] - scene["domain"]["min"][0]) / scene["domain"]["resolution"][0]
for a in range(3):
    assert vlo[a] <= lo[a] + 1e-4 and vhi[a] >= hi[a] - 1e-4, "volume bounds enclose the mesh"
    assert vlo[a] > lo[a] - 9 * dx and vhi[a] < hi[a] + 9 * dx, "volume bounds close to the mesh"
print("blender: ok")

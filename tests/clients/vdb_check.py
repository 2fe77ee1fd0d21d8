"""Reads a flipsim frame's .vdb with Debian's python3-openvdb and checks the grids against the
scene: names, class, voxel size, transform, and values (negative inside the liquid's mesh)."""
import json
import os
import sys

import pyopenvdb as vdb

out = sys.argv[1]
scene = json.load(open(os.path.join(out, "scene.json")))
lo = scene["domain"]["min"]
n = scene["domain"]["resolution"]
dx = (scene["domain"]["max"][0] - lo[0]) / n[0]
h = dx / scene["output"]["surface"]["resolution_scale"]
path = os.path.join(out, "vdb", "frame_0001.vdb")
grids, meta = vdb.readAll(path)
by_name = {g.name: g for g in grids}
fail = []
def check(ok, what):
    print(("ok   " if ok else "FAIL ") + what)
    if not ok:
        fail.append(what)

colored = "color" in scene["output"]["particle_attributes"]
want = {"surface", "surface_tracked", "v"} | ({"color"} if colored else set())
check(set(by_name) == want, "grids are %s: %s" % (sorted(want), sorted(by_name)))
s, v = by_name["surface"], by_name["v"]
t = by_name.get("surface_tracked")
if t is not None:
    # The tracked surface: a level set on the simulation's cells, negative in the liquid.
    check(t.gridClass == vdb.GridClass.LEVEL_SET and abs(t.transform.voxelSize()[0] - dx) < 1e-9,
          "surface_tracked is a level set of voxel size dx (%s, %g)" % (t.gridClass, t.transform.voxelSize()[0]))
    ta = t.getConstAccessor()
    check(ta.getValue(t.transform.worldToIndexCellCentered((lo[0] + 2 * dx, lo[1] + 2 * dx, lo[2] + 2 * dx))) < 0,
          "surface_tracked < 0 in the liquid")
check(s.gridClass == vdb.GridClass.LEVEL_SET, "surface is a level set (%s)" % s.gridClass)
check(s.valueTypeName == "float" and v.valueTypeName == "vec3s", "value types float, vec3s")
check(abs(s.transform.voxelSize()[0] - h) < 1e-9, "surface voxel size %g = dx / scale" % s.transform.voxelSize()[0])
check(abs(v.transform.voxelSize()[0] - dx) < 1e-9, "v voxel size %g = dx" % v.transform.voxelSize()[0])
o = s.transform.indexToWorld((0, 0, 0))
check(all(abs(o[a] - (lo[a] + 0.5 * h)) < 1e-9 for a in range(3)), "surface voxel (0,0,0) centre at domain min + h/2: %s" % (o,))
o = v.transform.indexToWorld((0, 0, 0))
check(all(abs(o[a] - (lo[a] + 0.5 * dx)) < 1e-9 for a in range(3)), "v voxel (0,0,0) centre at domain min + dx/2: %s" % (o,))
acc = s.getConstAccessor()
# The dam break's liquid fills the corner at the domain's min: deep inside there, air at the top corner.
inside = s.transform.worldToIndexCellCentered((lo[0] + 2 * dx, lo[1] + 2 * dx, lo[2] + 2 * dx))
outside = s.transform.worldToIndexCellCentered((lo[0] + (n[0] - 2) * dx, lo[1] + (n[1] - 2) * dx, lo[2] + (n[2] - 2) * dx))
check(acc.getValue(inside) < 0, "phi < 0 in the liquid (%g)" % acc.getValue(inside))
check(acc.getValue(outside) > 0, "phi > 0 in the air (%g)" % acc.getValue(outside))
check(s.activeVoxelCount() > 1000 and v.activeVoxelCount() > 100, "active voxels: surface %d, v %d" % (s.activeVoxelCount(), v.activeVoxelCount()))
check(meta.get("creator") == "flipsim" and meta.get("frame") == 1, "file metadata %s" % meta)
if colored:
    # The liquid's colour (the scene's first liquid) where it has been from the start.
    c = by_name["color"]
    want = scene["liquids"][0]["color"]
    got = c.getConstAccessor().getValue(c.transform.worldToIndexCellCentered((lo[0] + 2 * dx, lo[1] + 2 * dx, lo[2] + 2 * dx)))
    check(c.valueTypeName == "vec3s" and all(abs(got[a] - want[a]) < 1.0 / 255 for a in range(3)),
          "color in the liquid %s = its colour %s (to the cache's 1/255)" % (tuple(got), want))
sys.exit(1 if fail else 0)

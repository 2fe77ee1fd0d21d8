"""Blender scene -> flipsim scene JSON (docs/scene_format.md) plus OBJ files for the meshes.

Coordinates: flipsim's world is Y-up, Blender's is Z-up. A Blender point (x, y, z) is the
flipsim point (x, z, -y); that map is a proper rotation (det +1), so triangle winding and
handedness survive it. Every mesh is written in world coordinates at the first frame, already
converted, so flipsim needs no per-object transform.
"""
import json
import math
import os
import re

import numpy as np
from mathutils import Matrix, Vector

# Blender -> flipsim, as a 4x4 for transforms and a 3x3 for numpy point arrays.
TO_FLIPSIM = Matrix(((1, 0, 0, 0), (0, 0, 1, 0), (0, -1, 0, 0), (0, 0, 0, 1)))
TO_BLENDER = TO_FLIPSIM.transposed()  # a rotation: its inverse is its transpose
_R = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])

MESH_TYPES = {"MESH", "CURVE", "SURFACE", "META", "FONT"}
SCENE_FILE = "blender_scene.json"   # flipsim writes its resolved copy to scene.json beside it
SIDECAR_FILE = "blender_bake.json"  # what the loader needs to map results back onto objects


class ExportError(RuntimeError):
    pass


def num(x):
    """A Blender float property (float32) as the short decimal it was typed as: 0.95, not
    0.949999988079071; + 0.0 turns -0.0 into 0.0."""
    return float("%.7g" % x) + 0.0


def vec_to_flipsim(v):
    return [num(v[0]), num(v[2]), num(-v[1])]


def points_to_blender(p):
    """(N, 3) flipsim points or vectors -> Blender axes (inverse of the map above)."""
    out = np.empty((len(p), 3), dtype=np.float32)
    out[:, 0] = p[:, 0]
    out[:, 1] = -p[:, 2]
    out[:, 2] = p[:, 1]
    return out


def world_triangles(obj, depsgraph):
    """The evaluated (modifiers applied) mesh of obj as flipsim-world points and triangles."""
    eo = obj.evaluated_get(depsgraph)
    me = eo.to_mesh()
    try:
        me.calc_loop_triangles()
        co = np.empty(len(me.vertices) * 3, dtype=np.float64)
        me.vertices.foreach_get("co", co)
        tris = np.empty(len(me.loop_triangles) * 3, dtype=np.int32)
        me.loop_triangles.foreach_get("vertices", tris)
        npoly = len(me.polygons)
    finally:
        eo.to_mesh_clear()
    m = np.array(eo.matrix_world)
    world = co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]
    return world @ _R.T, tris.reshape(-1, 3), npoly


def _axis_aligned_box(pts, npoly):
    """(min, max) when the points are exactly the 8 corners of an axis-aligned box, else None."""
    if len(pts) != 8 or npoly not in (6, 12):
        return None
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    size = hi - lo
    if np.any(size <= 0):
        return None
    tol = 1e-6 * float(size.max())
    at_lo, at_hi = np.abs(pts - lo) <= tol, np.abs(pts - hi) <= tol
    if not np.all(at_lo | at_hi):
        return None
    codes = {tuple(row) for row in at_hi}
    return (lo, hi) if len(codes) == 8 else None


def _write_obj(path, pts, tris):
    with open(path, "w") as f:
        f.write("# flipsim_blender export, flipsim world coordinates (Y up)\n")
        np.savetxt(f, pts, fmt="v %.9g %.9g %.9g")
        np.savetxt(f, tris + 1, fmt="f %d %d %d")


def shape_of(obj, depsgraph, mesh_dir, stem):
    """The flipsim shape keys for obj: a box when allowed and exact, else an OBJ mesh."""
    pts, tris, npoly = world_triangles(obj, depsgraph)
    if len(tris) == 0:
        raise ExportError("object '%s' has no faces" % obj.name)
    if obj.flipsim.export_as == "AUTO":
        box = _axis_aligned_box(pts, npoly)
        if box is not None:
            return {"shape": "box", "min": box[0].tolist(), "max": box[1].tolist()}
    os.makedirs(mesh_dir, exist_ok=True)
    name = stem + ".obj"
    _write_obj(os.path.join(mesh_dir, name), pts, tris)
    # Relative to the scene file, so the cache folder can be moved as a whole.
    return {"shape": "mesh", "path": os.path.basename(mesh_dir) + "/" + name}


def domain_box(domain, resolution):
    """Domain min, max (flipsim axes) and [nx, ny, nz] from the object's world bounding box.

    The longest side gets `resolution` cells; the other sides are rounded to whole cells
    (flipsim's cells are cubes), keeping the min corner, so they may grow or shrink by up to
    half a cell."""
    corners = np.array([domain.matrix_world @ Vector(c) for c in domain.bound_box])
    corners = corners @ _R.T
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    size = hi - lo
    if np.any(size <= 0):
        raise ExportError("domain '%s' is flat" % domain.name)
    dx = float(size.max()) / resolution
    n = [max(1, int(round(s / dx))) for s in size]
    if math.prod(n) >= 2 ** 31:
        raise ExportError("domain has too many cells (%d x %d x %d)" % tuple(n))
    return lo.tolist(), [float(lo[a] + n[a] * dx) for a in range(3)], n, dx


def _maybe_animated(obj):
    while obj is not None:
        if obj.animation_data or obj.constraints:
            return True
        obj = obj.parent
    return False


def sample_motions(scene, objs, frame_start, frame_end, fps, report):
    """Keyframes motion for each object whose world transform changes over the frame range
    ({name: motion or None}); one key per frame, relative to the first frame in flipsim axes."""
    movers = [o for o in objs if _maybe_animated(o)]
    if not movers:
        return {}
    mats = {o.name: [] for o in movers}
    keep = scene.frame_current, scene.frame_subframe
    try:
        for f in range(frame_start, frame_end + 1):
            scene.frame_set(f)
            for o in movers:
                mats[o.name].append(o.matrix_world.copy())
    finally:
        scene.frame_set(keep[0], subframe=keep[1])
    motions = {}
    for name, ms in mats.items():
        m0_inv = ms[0].inverted()
        if all(_close(m, ms[0]) for m in ms):
            continue
        keys, prev, scaled = [], None, False
        for k, m in enumerate(ms):
            rel = TO_FLIPSIM @ m @ m0_inv @ TO_BLENDER
            loc, rot, scale = rel.decompose()
            scaled |= any(abs(s - 1) > 1e-4 for s in scale)
            # 'XYZ' is flipsim's order (about x, then y, then z); keeping each key compatible
            # with the last stops the linear interpolation from spinning the long way round.
            eul = rot.to_euler("XYZ", prev) if prev is not None else rot.to_euler("XYZ")
            prev = eul
            keys.append({"time": k / fps, "translate": list(loc),
                         "rotate": [math.degrees(a) for a in eul]})
        if scaled:
            report({"WARNING"}, "'%s': animated scale is ignored (flipsim moves solids rigidly)" % name)
        motions[name] = {"type": "keyframes", "keys": keys}
    return motions


def dump_json(doc):
    """Indented JSON with number arrays on one line, so the scene file stays readable."""
    text = json.dumps(doc, indent=1)
    return re.sub(r"\[\s+([-+0-9.eE,\s]+?)\s+\]",
                  lambda m: "[" + ", ".join(m.group(1).replace(",", " ").split()) + "]", text) + "\n"


def _close(a, b):
    return all(abs(a[i][j] - b[i][j]) < 1e-7 for i in range(4) for j in range(4))


def build_scene(context, domain, cache_dir, report):
    """Writes the meshes and SCENE_FILE into cache_dir; returns (scene path, sidecar dict)."""
    scene = context.scene
    s = domain.flipsim
    frame_start, frame_end = scene.frame_start, scene.frame_end
    fps = scene.render.fps / num(scene.render.fps_base)
    frames = frame_end - frame_start

    scene.frame_set(frame_start)  # shapes and rigid bodies start where frame_start has them
    depsgraph = context.evaluated_depsgraph_get()
    lo, hi, n, dx = domain_box(domain, s.resolution)
    mesh_dir = os.path.join(cache_dir, "meshes")
    if os.path.isdir(mesh_dir):
        for f in os.listdir(mesh_dir):
            if f.endswith(".obj"):
                os.remove(os.path.join(mesh_dir, f))

    members = [o for o in scene.objects
               if o is not domain and o.type in MESH_TYPES and o.flipsim.role not in {"NONE", "DOMAIN"}]
    members.sort(key=lambda o: o.name)  # a stable order: body index = obstacle index
    movable = [o for o in members if o.flipsim.role in {"SOURCE", "SINK"}
               or (o.flipsim.role == "OBSTACLE" and o.flipsim.density <= 0)]
    motions = sample_motions(scene, movable, frame_start, frame_end, fps, report)

    liquids, obstacles, sources, sinks, bodies = [], [], [], [], []
    for o in members:
        p = o.flipsim
        role = p.role
        target = {"LIQUID": liquids, "OBSTACLE": obstacles, "SOURCE": sources, "SINK": sinks}[role]
        item = shape_of(o, depsgraph, mesh_dir, "%s_%02d" % (role.lower(), len(target)))
        if role in {"LIQUID", "SOURCE"}:
            if any(p.velocity):
                item["velocity"] = vec_to_flipsim(p.velocity)
            if p.use_color:
                item["color"] = [num(c) for c in p.color]
            if p.viscosity > 0:
                item["viscosity"] = num(p.viscosity)
        if role == "OBSTACLE" and p.friction > 0:
            item["friction"] = num(p.friction)
        if role == "OBSTACLE" and p.density > 0:
            item["motion"] = {"type": "rigid", "density": num(p.density)}
            bodies.append({"body": len(obstacles), "object": o.name,
                           "matrix_world": [list(r) for r in o.matrix_world]})
        elif o.name in motions:
            item["motion"] = motions[o.name]
            item["pivot"] = [0.0, 0.0, 0.0]  # keys are transforms about the world origin
        target.append(item)

    solver = {"transfer": s.transfer.lower(), "particles_per_cell": s.particles_per_cell}
    if s.transfer == "FLIP":
        solver["flip_ratio"] = num(s.flip_ratio)
    doc = {
        "name": "blender",
        "domain": {"min": lo, "max": hi, "resolution": n},
        "gravity": vec_to_flipsim(scene.gravity) if scene.use_gravity else [0.0, 0.0, 0.0],
        "solver": solver,
        "liquids": liquids,
        "obstacles": obstacles,
        "sources": sources,
        "sinks": sinks,
        "output": {
            "fps": fps,
            "frames": frames,
            "particles": True,  # the point cloud, and `flipsim mesh` can re-mesh from them
            "surface": {"enabled": True, "format": "ply",
                        "resolution_scale": s.surface_resolution_scale,
                        "smoothing": s.surface_smoothing},
            "vdb": s.write_vdb,
            "preview": {"enabled": False},
        },
    }
    os.makedirs(cache_dir, exist_ok=True)
    path = os.path.join(cache_dir, SCENE_FILE)
    with open(path, "w") as f:
        f.write(dump_json(doc))
    sidecar = {"frame_start": frame_start, "frames": frames, "fps": fps, "dx": dx, "bodies": bodies}
    with open(os.path.join(cache_dir, SIDECAR_FILE), "w") as f:
        json.dump(sidecar, f, indent=1)
    if not liquids and not sources:
        report({"WARNING"}, "no LIQUID or SOURCE objects: the bake has no liquid")
    return path, sidecar

"""Showing a bake: the surface and particle meshes follow the frame, rigid bodies get keyframes.

The meshes are swapped in a frame_change_post handler rather than imported once per frame as
separate objects: one object keeps its materials and modifiers, and only the current frame's
data is in memory. Blender frame `cache_frame_start + k` shows flipsim frame k (held before
the first and after the last frame in the cache).
"""
import csv
import os
import re

import bpy
import numpy as np
from bpy.app.handlers import persistent
from mathutils import Matrix, Quaternion, Vector

from . import ply
from .export import TO_BLENDER, TO_FLIPSIM, points_to_blender

# > 0 while the exporter steps through frames to sample animation: nothing to load then.
suspended = 0

SURFACE_NAME = "flipsim_surface"
PARTICLES_NAME = "flipsim_particles"
BODY_ACTION_TAG = "flipsim_bodies"  # marks actions the loader made, so free/re-bake can drop them
REST_KEY = "flipsim_rest"           # an object's own transform and action from before the keys


def cache_path(domain):
    """The domain's cache folder as an absolute path (None for an unsaved file's relative path)."""
    raw = domain.flipsim.cache_directory
    if raw.startswith("//") and not bpy.data.filepath:
        return None
    return os.path.normpath(bpy.path.abspath(raw))


def frame_file(cache_dir, kind, k):
    return os.path.join(cache_dir, kind, "frame_%04d.ply" % k)


def last_frame(cache_dir, kind="surface"):
    """The highest k with frames 0..k all present (-1: none). A cancelled bake ends early."""
    folder = os.path.join(cache_dir, kind)
    if not os.path.isdir(folder):
        return -1
    have = {int(m.group(1)) for m in map(re.compile(r"frame_(\d+)\.ply$").match, os.listdir(folder)) if m}
    k = -1
    while k + 1 in have:
        k += 1
    return k


def _srgb_to_linear(c):
    # PLY colours are 8-bit display values (what Blender's own importer assumes); the colour
    # attribute holds scene-linear floats.
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def fill_mesh(me, data, with_faces):
    """Replaces me's geometry with a read_ply() result (flipsim axes -> Blender axes)."""
    v = data["vertex"]
    n = len(v)
    names = v.dtype.names
    me.clear_geometry()  # keeps the materials, drops geometry and attributes
    pos = points_to_blender(np.stack([v["x"], v["y"], v["z"]], axis=1))
    me.vertices.add(n)
    me.vertices.foreach_set("co", pos.ravel())
    if with_faces and "face" in data and len(data["face"]):
        tris = data["face"]
        nf = len(tris)
        me.loops.add(3 * nf)
        me.loops.foreach_set("vertex_index", tris.ravel())
        me.polygons.add(nf)
        me.polygons.foreach_set("loop_start", np.arange(0, 3 * nf, 3, dtype=np.int32))
        me.polygons.foreach_set("loop_total", np.full(nf, 3, dtype=np.int32))
        me.polygons.foreach_set("use_smooth", np.ones(nf, dtype=bool))
    if {"red", "green", "blue"} <= set(names):
        rgba = np.ones((n, 4), dtype=np.float32)
        rgba[:, :3] = _srgb_to_linear(np.stack([v["red"], v["green"], v["blue"]], axis=1) / 255.0)
        col = me.color_attributes.new("Col", "FLOAT_COLOR", "POINT")
        col.data.foreach_set("color", rgba.ravel())
        me.color_attributes.active_color = col
    if {"vx", "vy", "vz"} <= set(names):
        vel = points_to_blender(np.stack([v["vx"], v["vy"], v["vz"]], axis=1))
        me.attributes.new("velocity", "FLOAT_VECTOR", "POINT").data.foreach_set("vector", vel.ravel())
    me.update(calc_edges=True)


def update_domain(scene, domain, force=False):
    """Loads the frame that scene.frame_current shows into the domain's result objects."""
    s = domain.flipsim
    cache_dir = cache_path(domain)
    if not s.is_baked or cache_dir is None:
        return
    k = min(max(scene.frame_current - s.cache_frame_start, 0), s.cache_frames)
    targets = [(s.surface_object, "surface", True)]
    if s.load_particles:
        targets.append((s.particles_object, "particles", False))
    for obj, kind, with_faces in targets:
        if obj is None or obj.type != "MESH":
            continue
        path = frame_file(cache_dir, kind, k)
        try:
            stamp = "%s|%d" % (path, os.stat(path).st_mtime_ns)
        except OSError:
            stamp = ""
        if stamp == obj.get("flipsim_loaded") and not force:
            continue  # already showing it
        if stamp:
            fill_mesh(obj.data, ply.read_ply(path), with_faces)
        else:
            obj.data.clear_geometry()
        obj["flipsim_loaded"] = stamp


def update_scene(scene, force=False):
    for obj in scene.objects:
        if obj.flipsim.role == "DOMAIN" and obj.flipsim.is_baked:
            try:
                update_domain(scene, obj, force)
            except (OSError, ply.PlyError) as e:  # a damaged frame must not break playback
                print("flipsim: %s: %s" % (obj.name, e))


@persistent
def on_frame_change(scene, *args):
    if not suspended:
        update_scene(scene)


@persistent
def on_load(*args):
    for scene in bpy.data.scenes:
        update_scene(scene, force=True)


# --- creating the result objects ------------------------------------------------------------------

def _ensure_object(domain, attr, name):
    obj = getattr(domain.flipsim, attr)
    if obj is None or not obj.users_collection:
        obj = bpy.data.objects.new(name, bpy.data.meshes.new(name))
        # Beside the domain, so hiding the domain's collection hides its results too.
        coll = domain.users_collection[0] if domain.users_collection else bpy.context.scene.collection
        coll.objects.link(obj)
        setattr(domain.flipsim, attr, obj)
    return obj


def default_material(colored):
    """A clear water material; with vertex colours the liquid's colour tints it."""
    name = "flipsim_water_colored" if colored else "flipsim_water"
    mat = bpy.data.materials.get(name)
    if mat is not None:
        return mat
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    mat.diffuse_color = (0.4, 0.65, 0.9, 1.0)  # viewport solid mode
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    bsdf = nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (0.75, 0.9, 1.0, 1.0)
    bsdf.inputs["Transmission"].default_value = 1.0
    bsdf.inputs["Roughness"].default_value = 0.03
    bsdf.inputs["IOR"].default_value = 1.333
    if colored:
        attr = nodes.new("ShaderNodeAttribute")
        attr.attribute_name = "Col"
        attr.location = (-300, 200)
        links.new(attr.outputs["Color"], bsdf.inputs["Base Color"])
    return mat


def restore_rest(obj):
    """Undoes key_bodies on obj: drops the loader's action and puts back the object's own."""
    rest = obj.get(REST_KEY)
    if rest is None:
        return
    ad = obj.animation_data
    if ad is not None and ad.action is not None and ad.action.get(BODY_ACTION_TAG):
        old = ad.action
        ad.action = bpy.data.actions.get(rest.get("action") or "")
        bpy.data.actions.remove(old)
    obj.rotation_mode = rest["rotation_mode"]
    m = list(rest["matrix_basis"])
    obj.matrix_basis = Matrix([m[i:i + 4] for i in range(0, 16, 4)])
    del obj[REST_KEY]


def key_bodies(cache_dir, sidecar):
    """Location and quaternion keys for every rigid body from bodies.csv (one per frame)."""
    path = os.path.join(cache_dir, "bodies.csv")
    if not sidecar["bodies"] or not os.path.exists(path):
        return 0
    rows = {}
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            rows.setdefault(int(r["body"]), []).append(r)
    keyed = 0
    for b in sidecar["bodies"]:
        obj = bpy.data.objects.get(b["object"])
        body_rows = sorted(rows.get(b["body"], []), key=lambda r: int(r["frame"]))
        if obj is None or not body_rows:
            continue
        restore_rest(obj)
        ad = obj.animation_data
        obj[REST_KEY] = {"matrix_basis": [x for row in obj.matrix_basis for x in row],
                         "rotation_mode": obj.rotation_mode,
                         "action": ad.action.name if ad is not None and ad.action is not None else ""}
        w0 = Matrix(b["matrix_world"])
        c0 = Vector([float(body_rows[0][a]) for a in "xyz"])
        shape_to_com = Matrix.Translation(-c0) @ TO_FLIPSIM @ w0
        to_basis = Matrix.Identity(4)
        if obj.parent is not None:  # keys are in the parent's space (a parent assumed still)
            to_basis = (obj.parent.matrix_world @ obj.matrix_parent_inverse).inverted()
        frames, locs, quats, prev = [], [], [], None
        for r in body_rows:
            x = Vector([float(r[a]) for a in "xyz"])
            q = Quaternion([float(r[a]) for a in ("qw", "qx", "qy", "qz")])
            # A shape point p (flipsim) sits at x + R(q) (p - c0); map that back to Blender.
            world = TO_BLENDER @ Matrix.Translation(x) @ q.to_matrix().to_4x4() @ shape_to_com
            loc, rot, _ = (to_basis @ world).decompose()
            if prev is not None and prev.dot(rot) < 0:
                rot.negate()  # the same rotation, on the short way from the last key
            prev = rot
            frames.append(sidecar["frame_start"] + int(r["frame"]))
            locs.append(loc)
            quats.append(rot)
        action = bpy.data.actions.new("flipsim_" + obj.name)
        action[BODY_ACTION_TAG] = True
        for path_name, values, count in (("location", locs, 3), ("rotation_quaternion", quats, 4)):
            for i in range(count):
                fc = action.fcurves.new(path_name, index=i, action_group="flipsim")
                fc.keyframe_points.add(len(frames))
                co = np.empty(2 * len(frames), dtype=np.float32)
                co[0::2] = frames
                co[1::2] = [v[i] for v in values]
                fc.keyframe_points.foreach_set("co", co)
                for kp in fc.keyframe_points:  # one key per frame: straight lines between
                    kp.interpolation = "LINEAR"
                fc.update()
        obj.rotation_mode = "QUATERNION"
        obj.animation_data_create().action = action
        keyed += 1
    return keyed


def load_results(scene, domain, cache_dir, sidecar):
    """After a bake: records the cache range, makes the result objects, keys the bodies."""
    s = domain.flipsim
    s.cache_frame_start = sidecar["frame_start"]
    s.cache_frames = max(last_frame(cache_dir), 0)
    s.is_baked = last_frame(cache_dir) >= 0
    if not s.is_baked:
        return
    surface = _ensure_object(domain, "surface_object", SURFACE_NAME)
    if not surface.data.materials:
        first = ply.read_ply(frame_file(cache_dir, "surface", 0))["vertex"]
        surface.data.materials.append(default_material("red" in first.dtype.names))
    if s.load_particles:
        _ensure_object(domain, "particles_object", PARTICLES_NAME)
    elif s.particles_object is not None:
        s.particles_object.data.clear_geometry()
    key_bodies(cache_dir, sidecar)
    # Rendering an animation swaps the meshes between frames: with the interface locked the
    # render never reads a mesh while the handler replaces it.
    scene.render.use_lock_interface = True
    update_domain(scene, domain, force=True)


def clear_results(domain):
    """Empties the result meshes and removes the body keys (the objects and materials stay)."""
    s = domain.flipsim
    for obj in (s.surface_object, s.particles_object):
        if obj is not None and obj.type == "MESH":
            obj.data.clear_geometry()
            obj["flipsim_loaded"] = ""
    for obj in bpy.data.objects:
        if REST_KEY in obj:
            restore_rest(obj)
    s.is_baked = False
    s.cache_frames = 0


def register():
    bpy.app.handlers.frame_change_post.append(on_frame_change)
    bpy.app.handlers.load_post.append(on_load)


def unregister():
    for handlers, fn in ((bpy.app.handlers.frame_change_post, on_frame_change),
                         (bpy.app.handlers.load_post, on_load)):
        if fn in handlers:
            handlers.remove(fn)

"""flipsim for Blender: set up a liquid simulation with object roles, bake it with the flipsim
program, and play back its surface mesh, particles and rigid bodies.

Modules: props (settings), export (scene JSON and OBJ meshes), bake (operators, the flipsim
process), load (PLY frames into meshes, body keyframes, the frame handler), ply (reader),
ui (the Physics tab panel).
"""

bl_info = {
    "name": "flipsim",
    "author": "flipsim authors",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "Properties > Physics > flipsim",
    "description": "Liquid simulation with the flipsim FLIP/APIC solver: bake and play back",
    "category": "Physics",
}

if "bpy" in locals():  # F8 / script reload: pick up edited modules
    import importlib
    for _m in (props, ply, export, load, bake, ui):  # noqa: F821
        importlib.reload(_m)
else:
    from . import props, ply, export, load, bake, ui

import bpy  # noqa: E402,F401

_modules = (props, load, bake, ui)


def register():
    for m in _modules:
        m.register()


def unregister():
    for m in reversed(_modules):
        m.unregister()

"""The flipsim panel in the Properties editor's Physics tab."""
import bpy

from . import export
from .bake import FLIPSIM_OT_bake


class FLIPSIM_PT_physics(bpy.types.Panel):
    bl_label = "flipsim"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "physics"

    @classmethod
    def poll(cls, context):
        return context.object is not None and context.object.type in export.MESH_TYPES

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        obj = context.object
        p = obj.flipsim
        layout.prop(p, "role")
        draw = {"DOMAIN": _draw_domain, "LIQUID": _draw_liquid, "SOURCE": _draw_liquid,
                "OBSTACLE": _draw_obstacle, "SINK": _draw_sink}.get(p.role)
        if draw is not None:
            draw(context, layout, obj, p)


def _draw_domain(context, layout, obj, p):
    scene = context.scene
    col = layout.column()
    col.prop(p, "resolution")
    try:
        _, _, n, dx = export.domain_box(obj, p.resolution)
        col.label(text="%d x %d x %d cells of %.4g m" % (n[0], n[1], n[2], dx))
    except export.ExportError as e:
        col.label(text=str(e), icon="ERROR")
    col.prop(p, "cache_directory")

    box = layout.box()
    box.label(text="Solver")
    box.prop(p, "transfer")
    if p.transfer == "FLIP":
        box.prop(p, "flip_ratio", slider=True)
    box.prop(p, "particles_per_cell")
    box.prop(p, "threads")

    box = layout.box()
    box.label(text="Frames (the scene's range and rate)")
    box.prop(scene, "frame_start", text="Start")
    box.prop(scene, "frame_end", text="End")
    box.prop(scene.render, "fps")

    box = layout.box()
    box.label(text="Output")
    box.prop(p, "surface_resolution_scale")
    box.prop(p, "surface_smoothing")
    box.prop(p, "load_particles")
    box.prop(p, "write_vdb")

    col = layout.column()
    if p.is_baking:
        col.label(text="Baking: %d %% (Esc cancels)" % round(p.bake_progress), icon="TIME")
        return
    row = col.row(align=True)
    row.operator(FLIPSIM_OT_bake.bl_idname, text="Bake", icon="PHYSICS")
    if p.is_baked:
        row.operator(FLIPSIM_OT_bake.bl_idname, text="Resume").resume = True
    row.operator("flipsim.free", text="Free", icon="TRASH")
    if p.is_baked:
        col.label(text="Cached: flipsim frames 0-%d at frames %d-%d"
                  % (p.cache_frames, p.cache_frame_start, p.cache_frame_start + p.cache_frames))

def _draw_liquid(context, layout, obj, p):
    layout.prop(p, "export_as")
    layout.prop(p, "velocity")
    row = layout.row(heading="Colour")
    row.prop(p, "use_color", text="")
    sub = row.row()
    sub.active = p.use_color
    sub.prop(p, "color", text="")
    layout.prop(p, "viscosity")

def _draw_obstacle(context, layout, obj, p):
    layout.prop(p, "export_as")
    layout.prop(p, "friction", slider=True)
    layout.prop(p, "density")
    layout.label(text="Rigid body" if p.density > 0 else
                 "Animated: follows its keys" if obj.animation_data else "Static")

def _draw_sink(context, layout, obj, p):
    layout.prop(p, "export_as")


classes = (FLIPSIM_PT_physics,)


def register():
    for c in classes:
        bpy.utils.register_class(c)


def unregister():
    for c in reversed(classes):
        bpy.utils.unregister_class(c)

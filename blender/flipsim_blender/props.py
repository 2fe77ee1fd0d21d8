"""Settings: one property group on every object (`object.flipsim`) and the add-on preferences.

A single group for all roles keeps the data model flat (the panel shows only what the role
uses); the domain object also carries the solver settings and the state of its cache.
"""
import bpy
from bpy.props import (BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty,
                       IntProperty, PointerProperty, StringProperty)

ROLES = [
    ("NONE", "None", "Not part of the simulation"),
    ("DOMAIN", "Domain", "Its world bounding box is the simulation box; holds the solver settings and the cache"),
    ("LIQUID", "Liquid", "Liquid at the first frame"),
    ("OBSTACLE", "Obstacle", "A solid the liquid flows around (static, animated, or a rigid body)"),
    ("SOURCE", "Source", "Emits liquid during the whole bake"),
    ("SINK", "Sink", "Removes liquid that enters it"),
]


def _role_changed(self, context):
    # Helper objects (domain, initial liquid, sources, sinks) are not what should render:
    # show them as wireframes and keep them out of renders, as Blender's own fluid does.
    obj = self.id_data
    if self.role in {"DOMAIN", "LIQUID", "SOURCE", "SINK"}:
        obj.display_type = "WIRE"
        obj.hide_render = True
    elif self.role in {"NONE", "OBSTACLE"} and obj.display_type == "WIRE":
        obj.display_type = "TEXTURED"
        obj.hide_render = False


class FlipsimObjectSettings(bpy.types.PropertyGroup):
    role: EnumProperty(name="Role", items=ROLES, default="NONE", update=_role_changed)

    # --- every mesh role ---------------------------------------------------------------------
    export_as: EnumProperty(
        name="Shape", default="AUTO",
        items=[("AUTO", "Auto", "An axis-aligned box is sent as a box (exact), anything else as a mesh"),
               ("MESH", "Mesh", "Always export the evaluated mesh as an OBJ file")],
        description="How the object's shape is given to flipsim")

    # --- liquid and source ---------------------------------------------------------------------
    velocity: FloatVectorProperty(name="Velocity", size=3, subtype="VELOCITY", unit="VELOCITY",
                                  description="Initial velocity (liquid) or emission velocity (source), world axes")
    use_color: BoolProperty(name="Colour", default=False,
                            description="Give the liquid a colour: the surface mesh gets the vertex colours 'Col'")
    color: FloatVectorProperty(name="Colour", size=3, subtype="COLOR_GAMMA", min=0.0, max=1.0,
                               default=(0.1, 0.45, 0.8))
    viscosity: FloatProperty(name="Viscosity", min=0.0, max=1e7, default=0.0, unit="NONE",
                             description="Dynamic viscosity in Pa·s (water 0.001, honey 2-10; 0: inviscid)")

    # --- obstacle ------------------------------------------------------------------------------
    friction: FloatProperty(name="Friction", min=0.0, max=1.0, default=0.0,
                            description="Friction of the liquid on it: 0 free slip, 1 no slip")
    density: FloatProperty(name="Rigid Body Density", min=0.0, max=1e6, default=0.0,
                           description="kg/m³. Above 0 the obstacle is a rigid body moved by gravity and the "
                                       "liquid (water is 1000); 0: static or following its animation")

    # --- domain: solver --------------------------------------------------------------------------
    resolution: IntProperty(name="Resolution", min=4, max=4096, default=64,
                            description="Cells along the domain's longest side (cells are cubes)")
    cache_directory: StringProperty(name="Cache", subtype="DIR_PATH", default="//flipsim_cache",
                                    description="Folder for the scene file and flipsim's output")
    transfer: EnumProperty(
        name="Transfer", default="FLIP",
        items=[("FLIP", "FLIP", "FLIP/PIC blend (lively, splashy)"),
               ("APIC", "APIC", "Affine particle-in-cell (no FLIP noise, keeps rotation)"),
               ("PIC", "PIC", "Pure PIC (smooth, damped)")])
    flip_ratio: FloatProperty(name="FLIP Ratio", min=0.0, max=1.0, default=0.95,
                              description="FLIP share of the particle velocity update (1: pure FLIP)")
    particles_per_cell: IntProperty(name="Particles per Cell", min=1, max=64, default=8)
    threads: IntProperty(name="Threads", min=0, max=4096, default=0, description="0: all cores")

    # --- domain: outputs ---------------------------------------------------------------------------
    surface_resolution_scale: IntProperty(name="Surface Detail", min=1, max=8, default=2,
                                          description="Surface voxels per simulation cell along each axis")
    surface_smoothing: IntProperty(name="Smoothing", min=0, max=100, default=0,
                                   description="Mean-curvature smoothing iterations of the surface")
    load_particles: BoolProperty(name="Load Particles", default=False,
                                 description="Show the particles as a vertex-only mesh 'flipsim_particles'")
    write_vdb: BoolProperty(name="Write VDB", default=False,
                            description="Also write vdb/frame_NNNN.vdb (level set and velocity) for volume import")

    # --- domain: cache state (written by the bake, read by the frame handler) ----------------------
    is_baked: BoolProperty(default=False, options={"HIDDEN"})
    is_baking: BoolProperty(default=False, options={"HIDDEN", "SKIP_SAVE"})
    bake_progress: FloatProperty(name="Progress", subtype="PERCENTAGE", min=0, max=100,
                                 options={"SKIP_SAVE"})
    cache_frame_start: IntProperty(default=1, options={"HIDDEN"},
                                   description="Blender frame that shows flipsim frame 0")
    cache_frames: IntProperty(default=0, options={"HIDDEN"},
                              description="Last flipsim frame present in the cache")
    surface_object: PointerProperty(type=bpy.types.Object, name="Surface")
    particles_object: PointerProperty(type=bpy.types.Object, name="Particles")


class FlipsimPreferences(bpy.types.AddonPreferences):
    bl_idname = __package__

    flipsim_path: StringProperty(
        name="flipsim executable", subtype="FILE_PATH", default="",
        description="Path of the flipsim program. Empty: the FLIPSIM environment variable, else 'flipsim' on PATH")

    def draw(self, context):
        self.layout.prop(self, "flipsim_path")


classes = (FlipsimObjectSettings, FlipsimPreferences)


def register():
    for c in classes:
        bpy.utils.register_class(c)
    bpy.types.Object.flipsim = PointerProperty(type=FlipsimObjectSettings)


def unregister():
    del bpy.types.Object.flipsim
    for c in reversed(classes):
        bpy.utils.unregister_class(c)

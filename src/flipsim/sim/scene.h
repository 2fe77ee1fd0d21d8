/// @file sim/scene.h
/// A scene as plain data: what the JSON scene file describes (docs/scene_format.md), already
/// validated. The solver core never parses files; src/io/scene_json.* fills this struct.
#pragma once
#include <algorithm>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "flipsim/geometry/obstacle.h"
#include "flipsim/grid/grid_spec.h"
#include "flipsim/particles/seeding.h"
#include "flipsim/stages/advect.h"
#include "flipsim/stages/forces.h"
#include "flipsim/stages/level_set.h"
#include "flipsim/stages/project.h"
#include "flipsim/stages/solids.h"
#include "flipsim/stages/sources.h"

namespace flipsim {

/// flip: the FLIP/PIC blend of flip_ratio; pic: flip_ratio 0; apic: affine particle-in-cell
/// (Jiang et al. 2015), PIC velocities plus each particle's velocity gradient (stages/g2p.h).
enum class TransferKind { Flip, Pic, Apic };

/// What a run does with particles too fast for max_substeps (the CFL guard): stop with an
/// error, clamp their speed to what the substeps left allow, or remove them.
enum class RunawayPolicy { Stop, Clamp, Remove };

struct SolverSettings {
    TransferKind transfer = TransferKind::Flip;
    double flip_ratio = 0.95;
    AdvectionScheme advection = AdvectionScheme::RK2;
    double cfl = 3.0;
    int max_substeps = 64;
    RunawayPolicy runaway = RunawayPolicy::Stop;
    std::optional<double> fixed_dt;
    int particles_per_cell = 8;
    uint64_t seed = 1;
    double jitter = 1.0;
    double density = 1000.0;
    int extrapolation_layers = 0;  ///< 0 = automatic: ceil(cfl) + 2
    LevelSetParams level_set;
    bool volume_correction = true;  ///< density-based position correction (density_correction.h)
    /// Particle upkeep (the volume correction and the density control) runs at the simulated
    /// times k / upkeep_rate (1/s), at the end of the substep that reaches each: at the same
    /// times whatever the frame rate, so the liquid does not depend on how often frames are
    /// written.
    double upkeep_rate = 30.0;
    /// Particle density control (density_control.h): reseed interior cells below the minimum,
    /// thin cells above the maximum, at each upkeep. 0 = automatic: ppc / 2 and 2 ppc.
    bool density_control = true;
    int min_particles_per_cell = 0;
    int max_particles_per_cell = 0;
    /// Narrow-band FLIP (stages/narrow_band.h): particles only within `narrow_band_width`
    /// cells of the surface, the deep interior carried by the grid. Off by default
    /// (docs/method.md "Narrow-band FLIP" says why).
    bool narrow_band = false;
    double narrow_band_width = 4.0;
    int resolved_min_particles() const { return min_particles_per_cell > 0 ? min_particles_per_cell : std::max(1, particles_per_cell / 2); }
    int resolved_max_particles() const { return max_particles_per_cell > 0 ? max_particles_per_cell : 2 * particles_per_cell; }
    // pressure
    PressureSolverKind pressure_solver = PressureSolverKind::Mgpcg;
    double pressure_tolerance = 1e-6;
    int pressure_max_iterations = 2000;
    bool pressure_warm_start = true;  ///< CG starts from the last substep's pressure
    bool ghost_fluid = true;
    double theta_min = 0.01;
    bool cut_cells = true;  ///< false: staircase solids (a cell is solid if its centre is)
    double color_diffusion = 0;  ///< m²/s: how fast colours mix (stages/color_diffusion.h)
    double surface_tension = 0;  ///< σ, N/m (stages/surface_tension.h); water against air 0.0728
    // viscosity (stages/viscosity.h): the implicit solve's stopping rule
    double viscosity_tolerance = 1e-6;
    int viscosity_max_iterations = 2000;

    int resolved_extrapolation_layers() const;
    /// APIC carries no FLIP share: its particles take the grid velocity and gradient.
    double effective_flip_ratio() const { return transfer == TransferKind::Flip ? flip_ratio : 0.0; }
    bool apic() const { return transfer == TransferKind::Apic; }
};

enum class MeshFormat { Ply, Obj };
/// The particle cache's file format: binary PLY (io/ply.h) or OpenVDB Points (surface/particle_vdb.h).
enum class ParticleFormat { Ply, Vdb };

/// The liquid surface written with each frame (src/surface, docs/outputs.md).
struct SurfaceSettings {
    bool enabled = true;
    MeshFormat format = MeshFormat::Ply;
    int resolution_scale = 2;      ///< surface voxels per simulation cell along each axis
    double kernel_radius = 2.0;    ///< Zhu–Bridson kernel radius R, in simulation cells
    double particle_radius = 0.6;  ///< bulk particle radius r, in simulation cells
    int smoothing = 0;             ///< mean-curvature flow iterations (OpenVDB LevelSetFilter), each about as costly as the rasterization
    bool preserve_volume = true;   ///< undo the smoothing's volume change by an offset
    bool thin_sheets = true;       ///< sheets a particle layer or two thick mesh whole (src/surface/sheets.h)
};

/// Preview images of each frame and a movie of them (src/render, docs/outputs.md).
struct PreviewSettings {
    bool enabled = true;
    int width = 640, height = 360;
    int samples = 2;                      ///< camera rays per pixel (antialiasing, soft shadows)
    std::optional<Vec3d> camera_position;  ///< unset: a three-quarter view that frames the domain
    std::optional<Vec3d> camera_target;    ///< unset: the domain's centre
    double fov = 40.0;                    ///< vertical field of view, degrees
    bool movie = true;                    ///< preview.mp4 from the frames when the run ends (ffmpeg)
};

/// Diffuse particles (spray, foam, bubbles; src/whitewater, Ihmsen et al. 2012) computed from
/// what each frame wrote (the VDB's velocity and tracked surface), written to
/// whitewater/frame_NNNN.ply. Rates are per cell and second, ranges the potentials' clamps.
struct WhitewaterSettings {
    bool enabled = false;
    double time_step = 0.004;        ///< s: its own fixed step, the fields interpolated between frames
    int max_particles = 500000;      ///< no emission beyond this many
    double lifetime = 2.0;           ///< s: foam's (spray and bubbles keep theirs until they become foam)
    double trapped_air_rate = 100;   ///< new particles per cell per s at full trapped-air and energy potentials
    double wave_crest_rate = 100;    ///< the same for wave crests
    double vorticity_min = 10, vorticity_max = 40;    ///< 1/s: the trapped-air potential's clamp (|∇×u|)
    double curvature_min = 20, curvature_max = 80;   ///< 1/m: the wave-crest potential's (convex, moving out)
    double energy_min = 1, energy_max = 8;         ///< J/kg: the kinetic-energy potential's (|u|²/2)
    double buoyancy = 2.0;  ///< bubbles: upward push in units of gravity (Ihmsen's k_b)
    double drag = 0.8;      ///< bubbles: share of the liquid's velocity taken per step (k_d)
};

struct OutputSettings {
    double fps = 30.0;
    int frames = 60;
    bool particles = true;
    /// Extra per-particle properties in the particle cache: "affine" (APIC's velocity gradient,
    /// properties cxx ... czz; needs solver.transfer "apic"), and the attributes "age", "id",
    /// "source", "color" (ParticleAttribute bits), which the particles carry. The scene adds
    /// "color" when a liquid or source gives one: surfaces and previews are made from the
    /// particle frames, so those must hold it.
    bool particle_affine = false;
    uint32_t particle_attributes = 0;
    ParticleFormat particle_format = ParticleFormat::Ply;  ///< particles/frame_NNNN.ply or .vdb
    bool particle_half_velocity = false;  ///< "vdb" only: velocity as half floats (output.particle_velocity "half")
    SurfaceSettings surface;
    bool vdb = true;  ///< vdb/frame_NNNN.vdb: grids "surface" (level set) and "v" (velocity)
    bool vdb_pressure = false;  ///< and the grid "p": the pressure (Pa) at the cell centres of the liquid
    bool vtk = false; ///< vtk/particles_NNNN.vtp, vtk/surface_NNNN.vtp and their .pvd (io/vtk.h)
    PreviewSettings preview;
    WhitewaterSettings whitewater;
    /// checkpoint/frame_NNNN.ckpt every this many frames and at the end (0: only when
    /// interrupted); the last two are kept (io/checkpoint.h).
    int checkpoint_every = 10;
};

struct Scene {
    /// The name of a scene read from text without a file name (io::parse_scene); a scene file's
    /// name defaults to its file name without the extension.
    static constexpr const char* kDefaultName = "scene";
    std::string name = kDefaultName;
    Vec3d domain_min{0, 0, 0}, domain_max{1, 1, 1};
    Index3 resolution{32, 32, 32};
    Vec3d gravity{0, -9.81, 0};
    SolverSettings solver;
    DomainSides sides;
    double domain_friction = 0;          ///< the closed sides' friction (stages/friction.h)
    std::vector<LiquidSource> liquids;   ///< the liquid at t = 0
    std::vector<Source> sources;         ///< liquid added during the run (stages/sources.h)
    std::vector<Sink> sinks;             ///< liquid removed during the run
    std::vector<ForceField> forces;      ///< besides gravity (stages/forces.h)
    std::vector<Obstacle> obstacles;
    OutputSettings output;
    std::vector<std::string> warnings;  ///< found while loading (e.g. an open mesh); not saved

    GridSpec grid() const;
};

/// The built-in default scene (`flipsim run` with no file): a dam break in a unit box.
Scene default_dam_break(int resolution = 64);

std::string_view to_string(TransferKind k);
std::string_view to_string(RunawayPolicy p);
std::string_view to_string(MeshFormat f);
std::string_view to_string(ParticleFormat f);
std::string_view to_string(AdvectionScheme s);
std::string_view to_string(PressureSolverKind s);

}  // namespace flipsim

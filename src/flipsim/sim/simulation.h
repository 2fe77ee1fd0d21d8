/// @file sim/simulation.h
/// Sequences the stages of one substep (docs/architecture.md §1) and splits frames into CFL substeps.
/// It owns the state (particles, grids, scratch) but no algorithm: each stage is a free function
/// in stages/ with its inputs and outputs visible here.
#pragma once
#include <atomic>
#include <exception>
#include <vector>

#include "flipsim/core/timer.h"
#include "flipsim/particles/binning.h"
#include "flipsim/sim/scene.h"
#include "flipsim/stages/body_ledger.h"
#include "flipsim/stages/boundary.h"
#include "flipsim/stages/color_diffusion.h"
#include "flipsim/stages/density_control.h"
#include "flipsim/stages/density_correction.h"
#include "flipsim/stages/friction.h"
#include "flipsim/stages/labels.h"
#include "flipsim/stages/narrow_band.h"
#include "flipsim/stages/project.h"
#include "flipsim/stages/push_out.h"
#include "flipsim/stages/viscosity.h"

namespace flipsim {

struct SubstepStats {
    double dt = 0;
    ProjectStats pressure;
    ViscosityStats viscosity;
    double max_divergence = 0;  ///< max |∇·u| over FLUID cells after projection (1/s)
    size_t pushed = 0;
    size_t removed = 0;  ///< left through an open side
    int64_t emitted = 0;  ///< seeded by the sources, less what they thinned
    int64_t inflow = 0;   ///< seeded by the inflow sides, less what they thinned
    size_t drained = 0;  ///< removed by the sinks
    size_t escaped = 0;  ///< carried impossibly far past a closed side, clamped or removed (solver.runaway)
    StageTimes ms;
};

/// One stats.csv row.
struct FrameStats {
    int frame = 0;
    double time = 0;
    int substeps = 0;
    size_t particles = 0;
    size_t fluid_cells = 0;
    double liquid_volume = 0;       ///< m³, from the particle level set (level_set.h)
    double kinetic_energy = 0;      ///< J
    double max_speed = 0;           ///< m/s
    double max_divergence = 0;      ///< 1/s, after the frame's last projection
    int pressure_iterations = 0;    ///< largest among the frame's substeps
    int viscosity_iterations = 0;   ///< the viscous solve's, largest among the frame's substeps (0: inviscid)
    double pressure_residual = 0;   ///< largest final relative residual among the substeps
    bool pressure_converged = true;
    size_t pushed = 0;              ///< particles pushed out of walls during the frame
    size_t removed = 0;             ///< particles that left through open sides during the frame
    size_t inside_solids = 0;       ///< particles inside an obstacle at the frame's end (leaks)
    size_t reseeded = 0;            ///< particles added by density control at the frame's end
    size_t thinned = 0;             ///< particles removed by density control at the frame's end
    size_t runaway = 0;             ///< particles clamped or removed as too fast (solver.runaway)
    int64_t emitted = 0;            ///< particles the sources added during the frame (net of what they thinned)
    int64_t inflow = 0;             ///< particles the inflow sides added during the frame (net)
    size_t drained = 0;             ///< particles removed by the sinks during the frame
    double particle_volume = 0;     ///< m³ one particle stands for (dx³ / particles_per_cell), for the volume columns
    double ms_density_control = 0;  ///< wall time of the density control (its own column, not a stage of ms)
    double ms_surface = 0;          ///< wall time of the surface mesh and VDB output (filled by the caller)
    double ms_preview = 0;          ///< wall time of the preview image (filled by the caller)
    /// Whitewater (output.whitewater; src/whitewater): its particles of each kind at the frame's
    /// end and the wall time of stepping them (filled by the caller).
    size_t whitewater_spray = 0, whitewater_foam = 0, whitewater_bubbles = 0;
    double ms_whitewater = 0;
    double wall_seconds = 0;
    StageTimes ms;
};

/// A rigid body's row (bodies.csv): its obstacle index and state.
struct BodyRow {
    size_t obstacle = 0;
    RigidBodyState state;
};

/// Everything the next frame reads that the scene does not determine: a checkpoint
/// (io/checkpoint.h). Restored at a frame's end into a Simulation of the same scene, the run
/// goes on bit for bit as if it had never stopped.
struct SimulationState {
    int frame = 0;
    double time = 0;
    double volume_target = -1;        ///< the volume the frame-end correction holds
    double tracked_target = -1;       ///< the volume the tracked surface holds (< 0: none yet)
    bool surface_seeded = false;      ///< not constrained to the particles since seeding (constrain_surface_to_particles)
    double solids_t0 = 0, solids_dt = 0;  ///< the obstacles' placement over the last substep
    Particles particles;              ///< in the order the solver keeps them (cell order)
    uint32_t next_id = 0;             ///< the id the next new particle gets (with the id attribute)
    Array3<float> surface;            ///< the tracked surface (stages/surface.h)
    std::vector<float> pressure_last, pressure_prev;  ///< the pressure warm start's history
    Index3 pressure_history_n{};
    std::vector<BodyRow> bodies;      ///< the rigid bodies at the frame's end
    /// Narrow band (solver.narrow_band; empty without): each cell's band bits
    /// (stages/narrow_band.h) and the deep faces' carried velocity.
    Array3<uint8_t> band;
    MacVelocity carried;
    Array3<float> deep_phi;  ///< the tracked surface advected all through the liquid (band_surface)
    std::vector<Array3<float>> band_attributes;  ///< the deep liquid's particle attributes (BandAttributes)
};

/// Thrown by advance_frame() when a stop was requested (Simulation::request_stop, or the flag
/// given to stop_when): at most one substep after the request. The state is that of the last
/// substep, inside the frame: a run keeps the last whole frame's state to checkpoint instead.
struct StopRequested : std::exception {
    const char* what() const noexcept override { return "a stop was requested"; }
};

/// How a simulation starts: seeded from the scene's liquids, or without particles for restore()
/// to fill (a resume: seeding the scene first held all its particles beside the checkpoint's
/// and took 40 s at 256³, for nothing).
enum class SimulationStart { Seeded, ForRestore };

class Simulation {
  public:
    /// With SimulationStart::ForRestore, restore() must come before the first advance_frame()
    /// or substep(), which refuse (std::logic_error) until it does.
    explicit Simulation(const Scene& scene, SimulationStart start = SimulationStart::Seeded);
    // The placed obstacles point into scene_, so a copy would point into the original.
    Simulation(const Simulation&) = delete;
    Simulation& operator=(const Simulation&) = delete;

    const Scene& scene() const { return scene_; }
    const GridSpec& grid() const { return grid_; }
    const Particles& particles() const { return particles_; }
    /// The particles to edit between frames: what the solver keeps of them (bins, labels, the
    /// volume to hold) is recomputed before the next substep, which refuses (InputError) channels
    /// of different lengths; positions not finite or outside the domain meet the guards
    /// (solver.runaway), as those the flow puts there do.
    Particles& particles() {
        if (!particles_edited_) edited_count_ = particles_.size();
        particles_edited_ = true;
        measured_ = false;
        return particles_;
    }
    /// Moves obstacle `index` to the pose (translate, then rotate_degrees about x, y, z, about
    /// its pivot, as the scene's keyframes give it: relative to where the scene places it) by
    /// the end of the next frame, linearly, so the liquid sees the velocity of the move; then it
    /// stays there. The way a script animates an obstacle frame by frame. Static and keyframed
    /// obstacles only (InputError for the others: rigid bodies, deforming meshes, constant
    /// motion, an index out of range).
    void set_obstacle_pose(size_t index, const Vec3d& translate, const Vec3d& rotate_degrees);
    /// Replaces the particles, checked at once (InputError: lengths, and positions not finite
    /// or outside the domain); their attributes, affine channels and ids are made what the scene
    /// asks, zero or fresh for particles that lack them.
    void set_particles(Particles p);
    double time() const { return time_; }
    int frame() const { return frame_; }
    double particle_mass() const;
    double particle_volume() const;  ///< dx³ / particles_per_cell
    /// The liquid volume the frame-end correction holds (m³; < 0 until the first frame).
    double volume_target() const { return volume_target_; }
    /// The volume the tracked surface holds (m³, hold_tracked_volume; < 0 until the first frame,
    /// and without the volume correction or the tracked surface).
    double tracked_target() const { return tracked_target_; }

    /// The fastest particle's speed plus gravity's allowance (Bridson §3.3), in m/s.
    double speed_bound() const;
    /// Largest stable substep from the CFL condition (before frame clamping), for the speed
    /// bound umax.
    double cfl_dt(double umax) const;
    double cfl_dt() const { return cfl_dt(speed_bound()); }
    /// Advances by exactly dt. No particle may go farther than `reach` (m) past a closed side
    /// (the escape guard); by default escape_reach().
    SubstepStats substep(double dt, double reach);
    SubstepStats substep(double dt) { return substep(dt, escape_reach(speed_bound(), dt)); }
    /// How far past a closed side a particle may get in a substep of dt (the escape guard).
    double escape_reach(double umax, double dt) const;
    /// Advances to the next frame time (frame + 1) / fps and returns its stats row. Throws
    /// StopRequested when a stop was requested before one of its substeps.
    FrameStats advance_frame();
    /// Asks advance_frame() to stop before its next substep (any thread, or a signal handler:
    /// a lock-free atomic store). It stays asked until clear_stop().
    void request_stop() { stop_.store(true, std::memory_order_relaxed); }
    void clear_stop() { stop_.store(false, std::memory_order_relaxed); }
    /// Also stop when *a or *b is true (flags shared with others: a signal handler's, a
    /// caller's); null: none.
    void stop_when(const std::atomic<bool>* a, const std::atomic<bool>* b = nullptr) {
        stop_flags_[0] = a;
        stop_flags_[1] = b;
    }
    bool stop_requested() const {
        bool any = stop_.load(std::memory_order_relaxed);
        for (const std::atomic<bool>* f : stop_flags_) any = any || (f && f->load(std::memory_order_relaxed));
        return any;
    }
    /// Stats of the current state without advancing (frame 0's row).
    FrameStats measure();

    /// The state at the end of the current frame (after measure() or advance_frame()).
    SimulationState state() const;
    /// The same into `s`, whose arrays keep their memory where it is large enough (a run copies
    /// each frame's state into the last one's buffers instead of allocating a second state).
    void copy_state(SimulationState& s) const;
    /// Continues from a state taken by state() from a Simulation of the same scene.
    void restore(SimulationState s);

    // Read access for tests and tools.
    const MacVelocity& velocity() const { return vel_; }
    const CellLabels& labels() const { return labels_; }
    /// The particle level set (level_set.h) of the last classification.
    const Array3<float>& liquid_phi() const { return phi_; }
    /// The tracked surface the pressure reads (stages/surface.h), and its FLUID cells.
    const Array3<float>& surface_phi() const { return surface_; }
    const CellLabels& pressure_labels() const { return plabels_; }
    /// Each cell's liquid volume fraction at the last frame statistics (level_set.h).
    const Array3<float>& fraction() const { return fraction_; }
    const SolidGrid& solid_grid() const { return solid_; }
    /// The obstacles as placed over the last substep (at time() once it ended).
    const SolidStep& solids() const { return solids_; }
    const ProjectScratch& projection() const { return project_; }
    ProjectParams project_params(double dt) const;
    /// The last substep's dt (0 before the first): project_params(last_dt()) scales the last
    /// projection's pressure (pressure_field).
    double last_dt() const { return last_dt_; }
    /// The pressure (Pa) of the last substep at the cell centres the pressure solved for (0
    /// elsewhere; with viscosity the first projection's and the correction's together).
    Array3<float> pressure() const;
    /// The cells the last substep's pressure solved for, in cell order.
    std::vector<uint32_t> pressure_cells() const;
    /// The rigid bodies (obstacle index and state), in obstacle order.
    std::vector<BodyRow> bodies() const;
    /// Whether any liquid, source or inflow has a viscosity (the substep then solves for it).
    bool viscous() const { return viscous_; }
    /// Each cell's viscosity (Pa·s) at the last viscous solve.
    const Array3<float>& cell_viscosity() const { return mu_; }
    /// Narrow band: each cell's band bits (stages/narrow_band.h; empty when it is off).
    const Array3<uint8_t>& band() const { return band_; }

  private:
    /// Bins the particles and rebuilds labels, fill and level set from them, and with
    /// `volume_fractions` the cells' liquid fractions (only the frame statistics read them).
    void classify(StageClock& clock, bool volume_fractions, bool constrain_surface = true);
    void fill_state_stats(FrameStats& f);
    /// The sources' part of a substep's start: their liquid seeded and given their velocity
    /// (placed_sources_, the attributes of the new particles), counted into st.
    void emit(double dt, SubstepStats& st);
    /// The implicit viscosity over dt on vel_ (before the projection).
    ViscosityStats apply_viscous_step(double dt);
    /// How many particle upkeep times (k / solver.upkeep_rate, k >= 1) time t has reached.
    uint64_t upkeep_count(double t) const;
    /// The volume correction and the density control (the upkeep numbered `index`), into f.
    void upkeep(uint64_t index, FrameStats& f);
    /// Places the obstacles over [time_, time_ + dt] and rebuilds the solid grid if they move.
    void place_solids(double dt);
    /// Rigid bodies over a substep: placed with their velocity at its start (coupled_),
    /// gravity after the placement, the pressure's change after each projection, the wall
    /// contacts and the substep's motion after the last, and their state at its end.
    void place_bodies();
    void accelerate_bodies(double dt);
    void add_body_changes(const std::vector<std::array<double, 6>>& changes);
    bool contact_bodies(double dt);  ///< true when a contact changed a body's velocity
    void move_bodies(double dt);
    void finish_bodies();
    /// The cells' open fractions the liquid volume is limited to (level_set.h liquid_volume):
    /// with rigid bodies or deforming obstacles only.
    const Array3<float>* volume_open() const;
    /// The open fractions the tracked surface's volume is limited to: with deforming obstacles only.
    const Array3<float>* tracked_open() const;
    /// Narrow band: the band bits from the tracked surface as it is (with the obstacles, the
    /// sources and sinks of this substep).
    void update_band();
    /// Narrow band: the particles of deep cells removed, the band's empty grid-liquid cells
    /// filled, binned again (into bins_); returns whether any changed.
    bool maintain_band_particles();
    bool narrow_band() const { return scene_.solver.narrow_band; }
    /// Whether there is a tracked surface (solver.level_set.surface_tolerance > 0).
    bool tracking() const { return scene_.solver.level_set.surface_tolerance > 0 && surface_.size() == grid_.n; }
    Array3<uint8_t> band_, band_tmp_, band_near_;
    Array3<float> deep_phi_, deep_tmp_;  ///< the band's interior surface (band_surface), advected all through
    BandAttributes band_attr_;           ///< the deep liquid's particle attributes (with attributes only)
    Array3<float> band_attr_tmp_;
    MacVelocity carried_;  ///< the deep faces' velocity for the next substep (NaN: not carried)
    Vec3d carried_speed_;  ///< its largest |component| per axis
    BandScratch band_scratch_;
    FrictionParams friction_;
    std::vector<CoupledBody> coupled_;
    Array3<float> viscous_solid_;  ///< the solids' SDF the viscous solve reads (the bodies' shells left out)
    std::vector<RigidBodyState> body_placed_;  ///< each body as the solid grid placed it
    std::vector<Vec3d> body_velocity_;         ///< each body's velocity after its contacts
    bool awaiting_restore_ = false;            ///< built ForRestore and not restored yet
    BodyLedger ledger_;                        ///< what each body's particles received this substep
    MacArrays<float> p2g_weights_;             ///< P2G's Σ w per face, with rigid bodies only (the ledger's masses)
    std::vector<Vec3d> push_impulses_;         ///< the push-out's, per obstacle
    std::vector<Vec3d> body_end_;              ///< each body's centre at the substep's end

    Scene scene_;
    GridSpec grid_;
    Particles particles_;
    ParticleBins bins_;
    BinScratch bin_scratch_;
    MacVelocity vel_, vel_old_;
    FaceFlags valid_;
    FaceFlags flag_scratch_;  ///< the extrapolation's snapshots of the flags
    Array3<uint8_t> near_scratch_, near_tmp_;
    MacVelocity constrain_scratch_;
    SolidStep solids_;
    SolidGrid solid_;
    bool solid_built_ = false;
    double solids_t0_ = 0, solids_dt_ = 0;  ///< the placement solids_ describes
    int substep_in_frame_ = 0;              ///< for the guards' messages (from 1)
    /// The CFL guard before a substep: particles too fast for the substeps left stop the run,
    /// or are clamped or removed (solver.runaway); returns how many were.
    size_t guard_runaway(double remaining, int left, double umax);
    size_t guard_escaped(double reach, double dt);
    [[noreturn]] void fail(const std::string& stage, const std::string& what) const;
    Vec3d up_;         ///< against gravity, for extending the liquid into solids
    /// The scene's sources, then one per inflow side (a source over its first cells, below
    /// its level), in that order; inflow_from_ is the first inflow's position.
    std::vector<Source> sources_;
    size_t inflow_from_ = 0;
    InflowClips inflow_clips_;
    std::vector<PlacedRegion> placed_sources_;  ///< this substep's (the velocity they impose)
    EmitScratch emit_scratch_;
    InSources in_sources_;  ///< this substep's particles inside the sources
    ColorDiffusionScratch color_scratch_;
    std::vector<uint32_t> emitted_from_;
    Particles start_;  ///< positions at the start of the advection (x, y, z), for the sweep
    CellLabels labels_;   ///< by particles: FLUID cells hold one
    CellLabels plabels_;  ///< by the tracked surface: the cells the pressure solves for
    CellLabels wet_;      ///< FLUID in either: the cells gravity acts on
    Array3<float> phi_, fraction_, fill_;
    Array3<float> surface_, surface_tmp_;  ///< the tracked surface; the advection's output
    bool surface_seeded_ = false;  ///< surface_ is the sources' and the particles are as seeded (no constraint yet)
    ProjectScratch project_;
    /// Viscosity by liquid (then source, then inflow side) index, as particles' `source` numbers
    /// them; uniform: all the same, so no particle needs to carry its own.
    std::vector<double> viscosity_of_;
    bool viscous_ = false, uniform_viscosity_ = true;
    Array3<float> mu_, mu_tmp_;
    Array3<float> curvature_, curvature_tmp_;  ///< surface tension's κ (stages/surface_tension.h)
    ViscosityScratch viscosity_;
    std::vector<double> pressure_first_;  ///< the first projection's, while the correcting one runs
    /// The last projection's pressure (Pa) and its cells, kept aside when the volume correction
    /// borrows the projection's Poisson system (DensityScratch::shared_system); pressure() reads
    /// them while pressure_held_.
    std::vector<uint32_t> held_pressure_cells_;
    std::vector<float> held_pressure_;
    bool pressure_held_ = false;
    void hold_pressure();
    DensityScratch density_;
    DensityControlScratch density_control_;
    double volume_target_ = -1.0;
    double tracked_target_ = -1.0;
    /// Both volumes to hold, from the state as it is (a first frame, particles edited, an older
    /// checkpoint without the tracked one).
    void measure_volume_targets(FrameStats& f);
    /// Both targets follow what the sources and inflow sides added and what left, as a net
    /// count of particles.
    void add_to_volume_targets(int64_t net_particles);
    /// Whether any obstacle is `which`.
    bool any_obstacle(bool (*which)(const Obstacle&)) const;
    /// std::logic_error while a simulation built ForRestore has not been restored.
    void refuse_before_restore() const;
    uint32_t next_id_ = 0;
    /// Numbers the particles from `first` on with fresh ids (with the id attribute).
    void number_new_particles(size_t first);
    bool measured_ = false;  ///< bins_, labels_, fraction_ are of the current particles
    bool particles_edited_ = false;  ///< particles() was handed out for editing: check them first
    size_t edited_count_ = 0;        ///< how many there were then
    /// Checks the edited particles (InputError naming `where`; their positions too with
    /// `positions`) and forgets what was computed from the old ones.
    void accept_particles(const char* where, bool positions);
    std::atomic<bool> stop_{false};
    const std::atomic<bool>* stop_flags_[2] = {nullptr, nullptr};
    double time_ = 0;
    double last_dt_ = 0;
    int frame_ = 0;
};

}  // namespace flipsim

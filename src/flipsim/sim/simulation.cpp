#include "flipsim/sim/simulation.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "flipsim/core/error.h"
#include "flipsim/core/float_box.h"
#include "flipsim/core/heap.h"
#include "flipsim/core/parallel.h"
#include "flipsim/sim/diagnostics.h"
#include "flipsim/stages/advect.h"
#include "flipsim/stages/extrapolate.h"
#include "flipsim/stages/forces.h"
#include "flipsim/stages/body_ledger.h"
#include "flipsim/stages/g2p.h"
#include "flipsim/stages/level_set.h"
#include "flipsim/stages/p2g.h"
#include "flipsim/stages/surface.h"
#include "flipsim/stages/surface_tension.h"

namespace flipsim {

Simulation::Simulation(const Scene& scene, SimulationStart start)
    : scene_(scene), grid_(scene.grid()), awaiting_restore_(start == SimulationStart::ForRestore) {
    // The volume correction solves with the pressure's CG vectors and multigrid (idle then).
    density_.shared_pcg = &project_.pcg;
    density_.shared_multigrid = &project_.multigrid;
    density_.shared_system = &project_.system;  // the pressure is kept aside first (hold_pressure)
    density_.shared_disp = &vel_old_;            // dead between substeps (written whole at Save)
    SeedParams sp;
    sp.particles_per_cell = scene_.solver.particles_per_cell;
    sp.seed = scene_.solver.seed;
    sp.jitter = scene_.solver.jitter;
    const double glen = length(scene_.gravity);
    up_ = glen > 0 ? scene_.gravity * (-1.0 / glen) : Vec3d();
    // Each inflow side: a source over the cells along it, as deep as a substep carries the
    // inflow (ceil(cfl) cells), below its level.
    sources_ = scene_.sources;
    inflow_from_ = sources_.size();
    inflow_clips_ = inflow_clips(scene_.sides, scene_.gravity, scene_.domain_min, scene_.domain_max);
    const double depth = std::max(1.0, std::ceil(scene_.solver.cfl)) * grid_.dx;
    for (int a = 0; a < 3; ++a)
        for (int side = 0; side < 2; ++side) {
            const InflowSide& in = scene_.sides.inflow[a][side];
            if (!in.on) continue;
            Vec3d lo = grid_.origin, hi = grid_.max_corner();
            if (side == 0) hi[a] = std::min(hi[a], lo[a] + depth);
            else lo[a] = std::max(lo[a], hi[a] - depth);
            Source src;
            src.shape = Shape::box(lo, hi);
            src.velocity = in.velocity;
            src.clip = inflow_clips_.side[a][side];
            src.viscosity = in.viscosity;
            sources_.push_back(src);
        }
    // Viscosity: one value for all the liquid, or (where liquids differ) each particle's from
    // its liquid or source, which its `source` attribute numbers.
    for (const LiquidSource& l : scene_.liquids) viscosity_of_.push_back(l.viscosity);
    for (const Source& src : sources_) viscosity_of_.push_back(src.viscosity);
    for (double mu : viscosity_of_) {
        viscous_ = viscous_ || mu > 0;
        uniform_viscosity_ = uniform_viscosity_ && mu == viscosity_of_.front();
    }
    if (viscous_ && !uniform_viscosity_) scene_.output.particle_attributes |= kAttrSource;
    place_solids(0.0);
    friction_.domain = scene_.domain_friction;
    for (const Obstacle& o : scene_.obstacles) friction_.obstacles.push_back(o.friction);
    // APIC's particles start with their source's velocity gradient (a rotation's), so the first
    // P2G already carries the rotation exactly.
    sp.affine = scene_.solver.apic();
    sp.attributes = scene_.output.particle_attributes;
    // The tracked surface starts exact: flat where the sources are flat, whatever the jitter.
    if (scene_.solver.level_set.surface_tolerance > 0) {
        source_surface_phi(scene_.liquids, grid_, surface_);
        surface_seeded_ = true;
    }
    vel_.resize(grid_);
    vel_old_.resize(grid_);
    valid_.resize(grid_);
    labels_.resize(grid_.n);
    phi_.resize(grid_.n);
    if (awaiting_restore_) {
        // restore() brings the particles, the band, its carried velocity and attributes.
        if (narrow_band()) {
            band_attr_.mask = sp.attributes & (kAttrAge | kAttrSource | kAttrColor);
            band_attr_.field.assign(size_t(band_attr_.channels()), Array3<float>());
        }
        return;
    }
    if (narrow_band()) {
        // The band from the sources' exact surface, before any particle: the deep cells get
        // none (seeding them all and removing most held the whole liquid's particles at once:
        // 43 M of them for 2.7 M kept in the 256³ dam break).
        deep_phi_ = surface_;
        update_band();
        sp.skip = &band_;
        sp.skip_bits = kBandDeep;
    }
    particles_ = seed_liquids(scene_.liquids, grid_, sp, &solids_);
    number_new_particles(0);
    if (narrow_band()) {
        // The deep interior starts carried by the grid with the liquids' own velocity (what its
        // particles' P2G would have given it); the band's particles give theirs.
        band_attr_.mask = particles_.attributes() & (kAttrAge | kAttrSource | kAttrColor);
        band_attr_.field.assign(size_t(band_attr_.channels()), Array3<float>(grid_.n, std::numeric_limits<float>::quiet_NaN()));
        bin_particles(particles_, grid_, bins_, bin_scratch_, BinMode::Full);
        particles_to_grid(particles_, bins_, grid_, vel_, valid_);
        liquid_velocity_on_grid_faces(scene_.liquids, band_, grid_, vel_, valid_);
        liquid_attributes_in_deep_cells(scene_.liquids, band_, grid_, band_attr_);
        carried_speed_ = carry_grid_velocity(vel_, 0.0, band_, grid_, carried_);
        maintain_band_particles();
    }
}

void Simulation::update_band() {
    std::vector<BandKeep> keep;
    for (const PlacedRegion& r : placed_sources_) keep.push_back({r.lo, r.hi});
    if (!scene_.sinks.empty())
        for (const PlacedRegion& r : place_sinks(scene_.sinks, time_, grid_)) keep.push_back({r.lo, r.hi});
    band_surface(surface_, deep_phi_, grid_, deep_tmp_);
    band_cells(deep_tmp_, grid_, scene_.solver.narrow_band_width, solid_.has_obstacles ? &solid_.center_phi : nullptr, keep,
               band_, band_tmp_, band_near_);
}

bool Simulation::maintain_band_particles() {
    const SolverSettings& s = scene_.solver;
    // New hashes at every time (the time is part of the state, so a resumed run draws the same).
    uint64_t tbits = 0;
    std::memcpy(&tbits, &time_, sizeof tbits);
    const uint64_t key = s.seed * 0x9e3779b97f4a7c15ull ^ (tbits + 0x6e61727277ull) * 0xbf58476d1ce4e5b9ull;
    const BandStats st = maintain_band(grid_, band_, bins_, vel_, s.particles_per_cell, s.resolved_min_particles(), key,
                                       particles_, band_scratch_, solid_.has_obstacles ? &solid_.open : nullptr,
                                       band_attr_.mask ? &band_attr_ : nullptr);
    if (!st.removed && !st.seeded) return false;
    number_new_particles(particles_.size() - st.seeded);
    bin_particles(particles_, grid_, bins_, bin_scratch_, BinMode::Full);
    return true;
}

bool Simulation::any_obstacle(bool (*which)(const Obstacle&)) const {
    return std::any_of(scene_.obstacles.begin(), scene_.obstacles.end(), which);
}

const Array3<float>* Simulation::volume_open() const {
    // Only where solids move or deform: a static obstacle's cells count as they always did (the
    // same bits, and the checkpoints of older runs resume with the target they measured).
    const bool moving = any_obstacle([](const Obstacle& o) { return o.rigid() || o.deforming(); });
    return moving && solid_.has_obstacles ? &solid_.open : nullptr;
}

void Simulation::measure_volume_targets(FrameStats& f) {
    // The volumes to hold: the liquid's at the start (or where an edit or an older checkpoint
    // leaves it). The particles' through their level set's estimate, the tracked surface's
    // through its own: each holds what it measured, so the estimates' different biases (the
    // seeded lattice reads 0.05 dx low on a face-aligned surface) never move the liquid.
    if (volume_target_ < 0) {
        StageClock clock(f.ms);
        if (!measured_) classify(clock, true);
        volume_target_ = liquid_volume(fraction_, grid_, volume_open());
    }
    if (tracked_target_ < 0 && tracking()) tracked_target_ = tracked_volume(surface_, grid_, tracked_open());
}

void Simulation::add_to_volume_targets(int64_t net_particles) {
    if (net_particles == 0) return;
    const double v = double(net_particles) * particle_volume();
    if (volume_target_ >= 0) volume_target_ = std::max(0.0, volume_target_ + v);
    if (tracked_target_ >= 0) tracked_target_ = std::max(0.0, tracked_target_ + v);
}

const Array3<float>* Simulation::tracked_open() const {
    // Where a mesh grows or shrinks, the tracked field does not know it (inside the solid it
    // keeps whatever it was), so there the volume counts the open part only. A rigid body keeps
    // its volume and the field inside it moves with it; clipping at its cut cells instead made
    // the estimate change as it turned (a cube that must roll over stayed upright).
    const bool deforming = any_obstacle([](const Obstacle& o) { return o.deforming(); });
    return deforming && solid_.has_obstacles ? &solid_.open : nullptr;
}

void Simulation::number_new_particles(size_t first) {
    if (!particles_.has(kAttrId)) return;
    for (size_t i = first; i < particles_.size(); ++i) particles_.id[i] = next_id_++;
}

double Simulation::particle_volume() const {
    return grid_.dx * grid_.dx * grid_.dx / scene_.solver.particles_per_cell;
}

double Simulation::particle_mass() const {
    return scene_.solver.density * grid_.dx * grid_.dx * grid_.dx /
           scene_.solver.particles_per_cell;
}

double Simulation::speed_bound() const {
    // Bridson 2nd ed. §3.3: add sqrt(5 dx |g|) so gravity cannot push a particle past the CFL
    // distance within the step.
    // The deep liquid the grid carries moves no particle, but the CFL condition holds for it too.
    const double v = narrow_band() ? std::max(max_speed(particles_), length(carried_speed_)) : max_speed(particles_);
    return v + std::sqrt(5.0 * grid_.dx * length(scene_.gravity));
}

double Simulation::cfl_dt(double umax) const {
    double dt = umax > 0 ? scene_.solver.cfl * grid_.dx / umax : 1.0 / scene_.output.fps;
    // A moving obstacle goes at most one cell per substep, so its boundary condition and the
    // sweep against tunnelling see it move in small steps. Its speed is sampled over the
    // candidate step itself, so a keyframed move that starts within it is seen.
    if (!scene_.obstacles.empty()) {
        const double vs = max_obstacle_speed(scene_.obstacles, time_, std::min(dt, 1.0 / scene_.output.fps));
        if (vs > 0) dt = std::min(dt, grid_.dx / vs);
    }
    // A source's liquid must not leave its shape within one substep, or the next substep's
    // seeding leaves a gap behind it.
    if (!sources_.empty()) dt = std::min(dt, source_dt_limit(place_sources(sources_, time_, dt, grid_)));
    // Capillary waves: Brackbill, Kothe & Zemach's limit, with a safety factor.
    if (scene_.solver.surface_tension > 0)
        dt = std::min(dt, kCapillarySafety * capillary_dt(scene_.solver.density, grid_.dx, scene_.solver.surface_tension));
    return dt;
}

namespace {
/// Faces beside a rigid body less open than this are closed (stages/bodies.h).
constexpr double kMinBodyFaceOpen = 0.02;
}  // namespace

void Simulation::place_solids(double dt) {
    const bool moving = any_moving(scene_.obstacles);
    if (solid_built_ && !moving) return;  // static solids: built once
    solids_ = SolidStep(scene_.obstacles, time_, dt);
    build_solid_grid(solids_, scene_.sides, scene_.solver.cut_cells, grid_, solid_, &inflow_clips_);
    if (std::any_of(scene_.obstacles.begin(), scene_.obstacles.end(), [](const Obstacle& o) { return o.rigid(); })) {
        std::vector<bool> rigid;
        for (const Obstacle& o : scene_.obstacles) rigid.push_back(o.rigid());
        close_small_body_faces(solids_, rigid, grid_, kMinBodyFaceOpen, solid_.weights);
    }
    solid_built_ = true;
    solids_t0_ = time_;
    solids_dt_ = dt;
}

namespace {
double speed(const Particles& p, size_t i) {
    return std::sqrt(double(p.vx[i]) * p.vx[i] + double(p.vy[i]) * p.vy[i] + double(p.vz[i]) * p.vz[i]);
}

// Scales particle i's velocity down to `limit` (m/s) if it is faster; returns whether it was.
bool slow_down(Particles& p, size_t i, double limit) {
    const double v = speed(p, i);
    if (!(v > limit)) return false;
    const float k = float(limit / v);
    p.vx[i] *= k;
    p.vy[i] *= k;
    p.vz[i] *= k;
    // APIC: the gradient that came with the blown-up velocity goes down with it.
    if (p.affine_enabled())
        for (std::vector<float>& c : p.affine) c[i] *= k;
    return true;
}

/// Whether particle i lies in the box [lo, hi] (false for a NaN position).
bool inside_box(const Particles& p, size_t i, const Vec3d& lo, const Vec3d& hi) {
    return p.x[i] >= lo.x && p.x[i] <= hi.x && p.y[i] >= lo.y && p.y[i] <= hi.y && p.z[i] >= lo.z && p.z[i] <= hi.z;
}
}  // namespace

void Simulation::fail(const std::string& stage, const std::string& what) const {
    throw GuardError(frame_ + 1, substep_in_frame_, stage, what);
}

size_t Simulation::guard_runaway(double remaining, int left, double umax) {
    const double dt = cfl_dt(umax);
    if (remaining <= dt * left * (1 + 1e-9)) return 0;
    const SolverSettings& s = scene_.solver;
    // The speed at which the substeps left just cover the frame (cfl_dt's formula inverted).
    // A fast obstacle alone (not the particles) keeps the old rule: the substeps grow.
    const double limit = s.cfl * grid_.dx * left / remaining - std::sqrt(5.0 * grid_.dx * length(scene_.gravity));
    if (limit > 0 && max_speed(particles_) <= limit) return 0;
    char what[320];
    std::snprintf(what, sizeof what,
                  "particles at up to %.4g m/s need %.0f substeps for the rest of this frame, and max_substeps (%d) leaves %d; "
                  "raise solver.max_substeps or solver.cfl, or set solver.runaway to \"clamp\" or \"remove\"",
                  max_speed(particles_), std::ceil(remaining / dt), s.max_substeps, left);
    if (s.runaway == RunawayPolicy::Stop || !(limit > 0)) fail("cfl", what);
    std::vector<uint8_t> keep(particles_.size(), 1);
    size_t n = 0;
    for (size_t i = 0; i < particles_.size(); ++i) {
        if (s.runaway == RunawayPolicy::Remove) {
            if (speed(particles_, i) > limit) {
                keep[i] = 0;
                ++n;
            }
        } else {
            n += slow_down(particles_, i, limit);
        }
    }
    if (s.runaway == RunawayPolicy::Remove && n > 0) {
        particles_.compact(keep);
        measured_ = false;  // the bins describe particles that are gone
    }
    return n;
}

double Simulation::escape_reach(double umax, double dt) const {
    // No particle can go farther in a substep than the fastest one at its start, plus a cell
    // for the grid's interpolation and one for a moving obstacle's push (cfl_dt keeps those to a
    // cell a substep).
    return umax * dt + grid_.dx * (any_moving(scene_.obstacles) ? 2 : 1);
}

size_t Simulation::guard_escaped(double reach, double dt) {
    // Particles carried past a closed side of the domain farther than the substep lets any
    // particle move: the grid velocity grew within the substep far beyond what its dt was
    // chosen for, a blow-up the walls no longer hold. (A splash against a wall overshoots it by
    // less than a substep's travel and is pushed back.)
    const Vec3d lo = grid_.origin, hi = grid_.max_corner();
    const DomainSides& sides = scene_.sides;
    const float* pos[3] = {particles_.x.data(), particles_.y.data(), particles_.z.data()};
    auto past = [&](size_t i) {
        double d = 0;
        for (int a = 0; a < 3; ++a) {
            if (!sides.open[a][0]) d = std::max(d, lo[a] - pos[a][i]);
            if (!sides.open[a][1]) d = std::max(d, pos[a][i] - hi[a]);
        }
        return d;
    };
    // The farthest any particle lies past a closed side, from the extent of the positions: the
    // distance lo - x grows as x falls (rounding keeps that order), so the largest is lo - min x.
    // NaN positions count in neither, as in past().
    struct Extent {
        float lo[3], hi[3];
    };
    const float inf = std::numeric_limits<float>::infinity();
    const Extent ext = parallel_reduce_chunks(
        particles_.size(), 16384, Extent{{inf, inf, inf}, {-inf, -inf, -inf}},
        [&](size_t b, size_t e) {
            Extent c{{inf, inf, inf}, {-inf, -inf, -inf}};
            for (int a = 0; a < 3; ++a) {
                const float* v = pos[a];
                float mn = inf, mx = -inf;
                for (size_t i = b; i < e; ++i) {  // (x < mn ? x : mn) skips NaN and vectorizes
                    mn = v[i] < mn ? v[i] : mn;
                    mx = v[i] > mx ? v[i] : mx;
                }
                c.lo[a] = mn;
                c.hi[a] = mx;
            }
            return c;
        },
        [](Extent a, const Extent& b) {
            for (int k = 0; k < 3; ++k) {
                a.lo[k] = std::min(a.lo[k], b.lo[k]);
                a.hi[k] = std::max(a.hi[k], b.hi[k]);
            }
            return a;
        });
    double worst = 0;
    for (int a = 0; a < 3; ++a) {
        if (!sides.open[a][0]) worst = std::max(worst, lo[a] - ext.lo[a]);
        if (!sides.open[a][1]) worst = std::max(worst, ext.hi[a] - hi[a]);
    }
    if (!(worst > reach)) return 0;
    const SolverSettings& s = scene_.solver;
    std::vector<uint8_t> keep(particles_.size(), 1);
    size_t n = 0;
    for (size_t i = 0; i < particles_.size(); ++i)
        if (past(i) > reach) {
            keep[i] = 0;
            ++n;
        }
    char what[320];
    std::snprintf(what, sizeof what,
                  "%zu particles were carried up to %.3g cells past a closed side of the domain, farther than this substep "
                  "lets any particle move (%.3g cells): the flow blew up; lower solver.cfl, or set solver.runaway to \"clamp\" "
                  "or \"remove\"",
                  n, worst / grid_.dx, reach / grid_.dx);
    if (s.runaway == RunawayPolicy::Stop) fail("advect", what);
    if (s.runaway == RunawayPolicy::Remove) {
        particles_.compact(keep);
        if (!solids_.empty()) start_.compact(keep);
        return n;
    }
    // Clamped: the push-out puts them back on the wall they crossed; their speed is limited to
    // what the substep allows, so the blown-up velocity does not carry them off again.
    const double vmax = dt > 0 ? reach / dt : 0.0;
    for (size_t i = 0; i < particles_.size(); ++i)
        if (!keep[i]) slow_down(particles_, i, vmax);
    return n;
}

SimulationState Simulation::state() const {
    SimulationState s;
    copy_state(s);
    return s;
}

void Simulation::copy_state(SimulationState& s) const {
    s.frame = frame_;
    s.time = time_;
    s.volume_target = volume_target_;
    s.tracked_target = tracked_target_;
    s.surface_seeded = surface_seeded_;
    s.solids_t0 = solids_t0_;
    s.solids_dt = solids_dt_;
    s.particles = particles_;  // copy assignments: each vector reuses its capacity
    s.next_id = next_id_;
    s.surface = surface_;
    s.pressure_last = project_.last_q_per_dt;
    s.pressure_prev = project_.prev_q_per_dt;
    s.pressure_history_n = project_.history_n;
    s.bodies = bodies();
    if (narrow_band()) {
        s.band = band_;
        s.carried = carried_;
        s.deep_phi = deep_phi_;
        s.band_attributes = band_attr_.field;
    } else {
        s.band = {};
        s.carried = {};
        s.deep_phi = {};
        s.band_attributes.clear();
    }
}

namespace {
// A state that passed its checkpoint's checksum but does not fit this scene (a bug, or a file
// made by hand) is refused here, before any stage indexes a grid with it.
/// Particles the solver can take: channels and attributes of one length, positions finite and
/// inside the domain (unless not `positions`: the guards take care of those in a run). `refuse`
/// throws; `its` starts its messages about all of them.
template <class Refuse>
void check_particles(const Particles& p, const GridSpec& g, const std::string& its, Refuse&& refuse, bool positions = true) {
    for (int c = 0; c < p.channel_count(); ++c)
        if (p.channel(c).size() != p.size()) refuse(its + "particle channels differ in length");
    bool attributes_fit = true;
    p.for_each_array([&](const auto& a) { attributes_fit = attributes_fit && a.size() == p.size(); });
    if (!attributes_fit) refuse(its + "particle attributes differ in length");
    if (!positions) return;
    const Vec3d lo = g.origin, hi = g.max_corner();
    for (size_t i = 0; i < p.size(); ++i) {
        if (!inside_box(p, i, lo, hi) || !particle_is_finite(p, i))
            refuse("particle " + std::to_string(i) + " is outside the domain or not finite");
    }
}

void check_state(const SimulationState& s, const GridSpec& g, Index3 surface_size) {
    auto refuse = [](const std::string& what) { throw InputError("", "", "cannot resume from this state: " + what); };
    check_particles(s.particles, g, "its ", refuse);
    if (s.surface.size() != surface_size) refuse("its tracked surface is of another grid");
    if (s.pressure_history_n == g.n)
        for (const std::vector<float>* h : {&s.pressure_last, &s.pressure_prev})
            if (!h->empty() && h->size() != g.n.count()) refuse("its pressure history is of another grid");
    if (s.frame < 0 || !std::isfinite(s.time) || s.time < 0 || !std::isfinite(s.solids_t0) || !std::isfinite(s.solids_dt))
        refuse("its frame or time is not valid");
    if (!std::isfinite(s.volume_target) || !std::isfinite(s.tracked_target)) refuse("its volume targets are not finite");
}
}  // namespace

void Simulation::accept_particles(const char* where, bool positions) {
    // Edited in place, a particle out of the domain or not finite is the guards' to handle
    // (solver.runaway), as one the flow put there; lengths that differ would be read past.
    check_particles(
        particles_, grid_, "the ", [&](const std::string& what) { throw InputError(where, "", what + " (particles edited between frames)"); },
        positions);
    particles_edited_ = false;
    measured_ = false;
    surface_seeded_ = false;  // they are not as seeding left them
    // Liquid added or taken away: the volume the correction holds is what there is now.
    if (particles_.size() != edited_count_ && volume_target_ >= 0) volume_target_ = tracked_target_ = -1.0;
}

void Simulation::set_obstacle_pose(size_t index, const Vec3d& translate, const Vec3d& rotate_degrees) {
    const std::string where = "obstacles[" + std::to_string(index) + "]";
    if (index >= scene_.obstacles.size())
        throw InputError("set_obstacle_pose", "", "no obstacle " + std::to_string(index) + ": the scene has " +
                                                      std::to_string(scene_.obstacles.size()));
    Obstacle& o = scene_.obstacles[index];
    if (o.rigid() || o.deforming() || o.motion.kind == MotionKind::Constant)
        throw InputError("set_obstacle_pose", where,
                         std::string("is ") + (o.rigid() ? "a rigid body (the liquid moves it)" : o.deforming() ? "a deforming mesh (its frames move it)"
                                                                                           : "moving at a constant velocity") +
                             "; only static and keyframed obstacles take a pose");
    for (double c : {translate.x, translate.y, translate.z, rotate_degrees.x, rotate_degrees.y, rotate_degrees.z})
        if (!std::isfinite(c)) throw InputError("set_obstacle_pose", where, "the pose is not finite");
    // Where it is now (a static one at its scene placement).
    const Keyframe now = o.motion.kind == MotionKind::Keyframes ? o.motion.key_at(time_) : Keyframe{time_, {}, {}};
    o.motion.kind = MotionKind::Keyframes;
    o.motion.keys = {now, Keyframe{double(frame_ + 1) / scene_.output.fps, translate, rotate_degrees}};
    solid_built_ = false;  // it moves now: the solid grid follows it every substep
    measured_ = false;
}

void Simulation::set_particles(Particles p) {
    p.set_affine(scene_.solver.apic());
    const bool had_ids = p.has(kAttrId);
    p.set_attributes(scene_.output.particle_attributes);
    edited_count_ = particles_.size();
    particles_ = std::move(p);
    accept_particles("set_particles", true);
    if (!had_ids && particles_.has(kAttrId)) number_new_particles(0);
}

void Simulation::restore(SimulationState s) {
    check_state(s, grid_, surface_.size());
    // No projection of the restored state yet: its pressure is 0 until the next substep.
    held_pressure_cells_.clear();
    held_pressure_.clear();
    pressure_held_ = true;
    if (s.particles.affine_enabled() != scene_.solver.apic())
        throw InputError("", "", std::string("cannot resume from this state: its particles ") +
                                     (scene_.solver.apic() ? "have no APIC affine velocities" : "carry APIC affine velocities") +
                                     ", but the scene's solver.transfer is '" + std::string(to_string(scene_.solver.transfer)) + "'");
    if (s.particles.attributes() != scene_.output.particle_attributes)
        throw InputError("", "", "cannot resume from this state: its particles carry other attributes than the scene's "
                                 "output.particle_attributes");
    particles_ = std::move(s.particles);
    particles_edited_ = false;  // an edit of the particles restore() replaced is gone with them
    next_id_ = s.next_id;
    frame_ = s.frame;
    time_ = s.time;
    volume_target_ = s.volume_target;
    tracked_target_ = s.tracked_target;
    surface_ = std::move(s.surface);
    surface_seeded_ = s.surface_seeded;
    if (narrow_band()) {
        if (s.band.size() != grid_.n || s.deep_phi.size() != grid_.n || s.carried.u.size() != grid_.face_size(0) || s.carried.v.size() != grid_.face_size(1) ||
            s.carried.w.size() != grid_.face_size(2))
            throw InputError("", "", "cannot resume from this state: it has no narrow band of this grid, and the scene's "
                                     "solver.narrow_band is on");
        band_ = std::move(s.band);
        carried_ = std::move(s.carried);
        deep_phi_ = std::move(s.deep_phi);
        if (s.band_attributes.size() != band_attr_.field.size())
            throw InputError("", "", "cannot resume from this state: its narrow band carries other particle attributes than the scene's");
        for (const Array3<float>& f : s.band_attributes)
            if (f.size() != grid_.n) throw InputError("", "", "cannot resume from this state: its narrow band's attributes are of another grid");
        band_attr_.field = std::move(s.band_attributes);
        carried_speed_ = carried_speed(carried_);
    }
    project_.last_q_per_dt = std::move(s.pressure_last);
    project_.prev_q_per_dt = std::move(s.pressure_prev);
    project_.history_n = s.pressure_history_n;
    const std::vector<BodyRow> here = bodies();
    if (s.bodies.size() != here.size())
        throw InputError("", "", "cannot resume from this state: it has " + std::to_string(s.bodies.size()) +
                                     " rigid bodies, the scene " + std::to_string(here.size()));
    for (size_t b = 0; b < here.size(); ++b) {
        if (s.bodies[b].obstacle != here[b].obstacle)
            throw InputError("", "", "cannot resume from this state: its rigid bodies are other obstacles than the scene's");
        scene_.obstacles[here[b].obstacle].motion.body = s.bodies[b].state;
    }
    // Moving obstacles as the last substep placed them (static ones are as the constructor built them).
    if (any_moving(scene_.obstacles)) {
        const double t = time_;
        time_ = s.solids_t0;
        solid_built_ = false;
        place_solids(s.solids_dt);
        time_ = t;
    }
    // What the frame's statistics left for the next substep: bins, labels, level set and
    // pressure cells of these particles. The tracked surface was already held to them.
    StageTimes ms;
    StageClock clock(ms);
    classify(clock, true, /*constrain_surface=*/false);
    measured_ = true;
    awaiting_restore_ = false;
}

void Simulation::refuse_before_restore() const {
    if (awaiting_restore_) throw std::logic_error("Simulation built ForRestore was stepped before restore()");
}

ProjectParams Simulation::project_params(double dt) const {
    ProjectParams pp;
    pp.solver = scene_.solver.pressure_solver;
    pp.tolerance = scene_.solver.pressure_tolerance;
    pp.max_iterations = scene_.solver.pressure_max_iterations;
    pp.warm_start = scene_.solver.pressure_warm_start;
    pp.poisson.ghost_fluid = scene_.solver.ghost_fluid;
    pp.poisson.theta_min = scene_.solver.theta_min;
    pp.dt = dt;
    pp.density = scene_.solver.density;
    if (scene_.solver.surface_tension > 0) {
        pp.poisson.curvature = &curvature_;
        pp.poisson.jump_per_curvature = scene_.solver.surface_tension * dt / (scene_.solver.density * grid_.dx);
    }
    return pp;
}

void Simulation::classify(StageClock& clock, bool volume_fractions, bool constrain_surface) {
    bin_particles(particles_, grid_, bins_, bin_scratch_);
    // Narrow band: no particles deep down, enough in the band (it moves with the surface).
    if (narrow_band()) maintain_band_particles();
    clock.lap(Stage::Binning);
    label_cells(bins_, grid_, labels_, &fill_, scene_.solver.particles_per_cell,
                solid_.has_obstacles ? &solid_.open : nullptr);
    if (narrow_band()) label_grid_liquid(band_, labels_);
    clock.lap(Stage::Labels);
    const double tol = scene_.solver.level_set.surface_tolerance;
    build_liquid_phi(particles_, bins_, labels_, grid_, scene_.solver.level_set,
                     scene_.solver.particles_per_cell, phi_, volume_fractions ? &fraction_ : nullptr,
                     // Without tracking, substeps without obstacles need phi only where the
                     // pressure reads it; the extension into solids and the tracked surface's
                     // constraint read the whole band (the same band every call).
                     !volume_fractions && !solid_.has_obstacles && tol <= 0);
    extend_liquid_into_solids(solid_, up_, grid_.dx, labels_, phi_);
    // Without the ghost fluid the surface is at air cell centres: any φ < 0 is FLUID.
    const double snap = scene_.solver.ghost_fluid ? scene_.solver.theta_min * grid_.dx : 0.0;
    if (tol > 0 && constrain_surface) {
        constrain_surface_to_particles(phi_, tol, 2 * snap + 0.05 * grid_.dx, grid_, surface_,
                                       solid_.has_obstacles ? &solid_.center_phi : nullptr,
                                       (scene_.solver.level_set.kernel_radius + 1.0) * grid_.dx, surface_seeded_);
        surface_seeded_ = false;
    } else if (tol <= 0) {
        surface_ = phi_;
    }
    flipsim::pressure_labels(labels_, surface_, snap, &fill_, plabels_);
    // Sinks are air for the pressure, with p = 0 on their surface: liquid flows into them.
    if (!scene_.sinks.empty()) open_sinks(place_sinks(scene_.sinks, time_, grid_), grid_, {&phi_, &surface_}, plabels_);
    clock.lap(Stage::LevelSet);
}

SubstepStats Simulation::substep(double dt, double reach) {
    refuse_before_restore();
    if (particles_edited_) accept_particles("particles()", false);
    SubstepStats st;
    st.dt = dt;
    const SolverSettings& s = scene_.solver;
    const int layers = s.resolved_extrapolation_layers();
    StageClock clock(st.ms);
    place_bodies();
    place_solids(dt);                                                      clock.lap(Stage::Boundary);
    accelerate_bodies(dt);
    // Sources seed their empty sub-cells and give the liquid inside them their velocity before
    // the particles are binned, so the transfer sees them.
    emit(dt, st);
    clock.lap(Stage::Sources);
    // Bins, labels, cell fill, level set and tracked surface (volume fractions: per frame).
    // Right after the frame statistics they are already those of these particles (the same
    // band, so the same bits), unless obstacles moved.
    const bool fresh = measured_ && !any_moving(scene_.obstacles) &&
                       scene_.solver.level_set.surface_tolerance > 0;
    measured_ = false;
    if (!fresh) classify(clock, false);
    if (!placed_sources_.empty()) {  // the liquid in the sources, which moves with them this substep
        find_in_sources(placed_sources_, bins_, grid_, particles_, in_sources_);
        clock.lap(Stage::Sources);
    }
    // Colours mix over the substep (the bins are of these particles).
    if (s.color_diffusion > 0) {
        diffuse_colors(grid_, s.color_diffusion, dt, bins_, particles_, color_scratch_);
        clock.lap(Stage::Sources);
    }
    particles_to_grid(particles_, bins_, grid_, vel_, valid_, coupled_.empty() ? nullptr : &p2g_weights_);
    // The faces beside each body, for what its particles will really receive (body_ledger.h).
    if (!coupled_.empty()) {
        std::vector<size_t> ids;
        for (const CoupledBody& c : coupled_) ids.push_back(c.obstacle);
        open_body_ledger(solids_, ids, grid_, vel_, p2g_weights_, particle_mass(), ledger_);
    }
    // Narrow band: the deep faces take the velocity the grid carried there.
    if (narrow_band()) use_carried_velocity(band_, carried_, grid_, vel_, valid_);
                                                                           clock.lap(Stage::P2G);
    const FaceWeights& weights = solid_.weights;
    const MacVelocity* solid_vel = solid_.has_solid_velocity ? &solid_.velocity : nullptr;
    // The FLIP delta needs u_old wherever G2P will sample, so extrapolate before saving it.
    apply_solid_boundary(weights, vel_, &valid_, solid_vel);
    release_obstacle_faces(solid_, grid_, valid_);
    extrapolate_velocity(layers, grid_, valid_, vel_, flag_scratch_);
    constrain_velocity_at_solids(solids_, solid_, grid_, vel_, constrain_scratch_);
                                                                           clock.lap(Stage::Extrapolate);
    vel_old_ = vel_;                                                       clock.lap(Stage::Save);
    wet_labels(labels_, plabels_, wet_);
    add_body_force(scene_.gravity, dt, wet_, weights, grid_, vel_);
    apply_force_fields(scene_.forces, time_, dt, wet_, weights, grid_, vel_);
                                                                           clock.lap(Stage::Forces);
    apply_solid_boundary(weights, vel_, nullptr, solid_vel);               clock.lap(Stage::Boundary);
    auto pressure_failed = [&](const ProjectStats& ps) {
        char what[320];
        std::snprintf(what, sizeof what,
                      "the pressure solve did not converge: relative residual %.3g after %d iterations, tolerance %.3g "
                      "(raise solver.pressure.max_iterations, or look for a flow that blows up)",
                      ps.residual, ps.iterations, s.pressure_tolerance);
        fail("pressure", what);
    };
    // Surface tension: the curvature of the surface the pressure reads, for its jump σκ.
    if (s.surface_tension > 0) surface_curvature(surface_, grid_, curvature_, curvature_tmp_);
    // Rigid bodies take part in the solve: their velocity comes out with the pressure's.
    ProjectBodies coupled;
    if (!coupled_.empty()) {
        coupled.bodies = &coupled_;
        coupled.solids = &solids_;
    }
    ProjectBodies* with_bodies = coupled_.empty() ? nullptr : &coupled;
    ProjectParams first = project_params(dt);
    if (solid_.source.size() == grid_.n) first.solid_source = &solid_.source;  // deforming obstacles
    pressure_held_ = false;  // the projection's system is the pressure's again
    st.pressure = project(plabels_, surface_, weights, grid_, first, project_, vel_, solid_vel, with_bodies);
    if (!st.pressure.converged) pressure_failed(st.pressure);
    add_body_changes(coupled.changes);
    // A correcting projection (after the viscous step, after a contact): no warm start and no
    // jump (the surface's pressure acted in the first), down to the divergence the first one
    // left; the same cells (the same labels), so the pressure is the sum.
    auto correct_projection = [&](ProjectBodies* bodies) {
        ProjectParams again = project_params(dt);
        again.solid_source = first.solid_source;  // the liquid's divergence the first one set there
        again.warm_start = false;
        again.poisson.curvature = nullptr;
        again.residual_floor = s.pressure_tolerance * st.pressure.rhs_max;
        pressure_first_ = project_.pressure;
        const ProjectStats pc = project(plabels_, surface_, weights, grid_, again, project_, vel_, solid_vel, bodies);
        if (!pc.converged) pressure_failed(pc);
        for (size_t u = 0; u < project_.pressure.size(); ++u) project_.pressure[u] += pressure_first_[u];
        st.pressure.iterations += pc.iterations;
        st.pressure.residual = std::max(st.pressure.residual, pc.residual);
    };
    if (viscous_) {
        // Viscosity acts on the projected field, whose gravity-driven pressure is already in
        // place: before the projection it would see gravity's uniform push, which it cannot
        // resist (no strain), and the projection after it would turn that into an inviscid
        // collapse of ~g·dt every substep. A second projection then removes the little
        // divergence the viscous step made (its pressure is a correction, so no warm start), down
        // to the divergence the first one left.
        clock.lap(Stage::Pressure);
        st.viscosity = apply_viscous_step(dt);
        clock.lap(Stage::Viscosity);
        apply_solid_boundary(weights, vel_, nullptr, solid_vel);
        for (size_t b = 0; b < coupled_.size(); ++b) {  // the first projection moved the bodies
            const RigidBodyState& now = scene_.obstacles[coupled_[b].obstacle].motion.body;
            coupled_[b].dv = now.v - body_placed_[b].v;
            coupled_[b].dw = now.w - body_placed_[b].w;
        }
        correct_projection(with_bodies);
        add_body_changes(coupled.changes);
    }
    if (!coupled_.empty() && contact_bodies(dt)) {
        // A contact changed a body's velocity after the liquid was made to fit the old one:
        // fit the liquid to the new one (the body held, as the wall holds it), or the liquid
        // beside a body resting on the floor is pushed away every substep.
        std::vector<CoupledBody> held = coupled_;
        for (size_t b = 0; b < held.size(); ++b) {
            const RigidBodyState& now = scene_.obstacles[held[b].obstacle].motion.body;
            for (Mat3* m : {&held[b].inverse.linear, &held[b].inverse.angular})  // K = 0: held
                for (auto& row : m->m) row[0] = row[1] = row[2] = 0.0;
            held[b].dv = now.v - body_placed_[b].v;
            held[b].dw = now.w - body_placed_[b].w;
        }
        ProjectBodies fit;
        fit.bodies = &held;
        fit.solids = &solids_;
        correct_projection(&fit);
    }
    // In parallel and without an early exit, so the loop vectorizes (a scalar pass over all
    // faces took a few ms a substep at 128³).
    for (int a = 0; a < 3; ++a) {
        const float* u = vel_[a].data();
        const bool finite = parallel_reduce_chunks(
            vel_[a].count(), size_t(1) << 16, true,
            [u](size_t b, size_t e) {
                unsigned all = 1;
                for (size_t f = b; f < e; ++f) all &= finite_bit(u[f]);
                return all == 1;
            },
            [](bool x, bool y) { return x && y; });
        if (!finite) fail("pressure", "a grid velocity is not finite (NaN or Inf) after the projection");
    }
    st.max_divergence = max_fluid_divergence(vel_, plabels_, grid_, solid_vel ? &weights : nullptr, solid_vel);
    // The bodies' contacts, then their motion over the substep as it now is (for the
    // extrapolation's solid velocities, the sweep and the push-out).
    if (!coupled_.empty()) move_bodies(dt);
                                                                           clock.lap(Stage::Pressure);
    mark_fluid_faces(plabels_, weights, grid_, valid_);
    if (friction_.any()) {
        apply_friction(friction_, solids_, scene_.sides, weights, valid_, grid_, scene_.gravity, dt, vel_, constrain_scratch_);
        clock.lap(Stage::Boundary);
    }
    if (!coupled_.empty()) charge_projection(weights, plabels_, project_.system, vel_, vel_old_, grid_, s.density, ledger_);
    if (solid_.has_obstacles) release_cut_surface_faces(plabels_, weights, grid_, valid_);
    mark_ballistic_faces(labels_, plabels_, weights, grid_, valid_, near_scratch_, near_tmp_);
    release_obstacle_faces(solid_, grid_, valid_);
    // The liquid inside a source moves with it: its faces keep the source's velocity.
    impose_source_velocity(placed_sources_, grid_, weights, vel_, valid_);
    extrapolate_velocity(layers, grid_, valid_, vel_, flag_scratch_, s.apic());
    constrain_velocity_at_solids(solids_, solid_, grid_, vel_, constrain_scratch_);
    // Inside a rigid body the closed faces hold its velocity; their FLIP change would hand the
    // body's acceleration to the liquid beside it a second time (the pressure already moved the
    // open faces with it), and momentum with it (8 % a second with FLIP 0.95): none there.
    if (!coupled_.empty()) hold_body_faces(solids_, solid_.weights, grid_, vel_, vel_old_);
                                                                           clock.lap(Stage::Extrapolate);
    // G2P and advection in one pass (the velocity G2P samples is the scheme's first stage);
    // with obstacles it also keeps the start positions for the sweep against tunnelling. The
    // pass is timed as G2P.
    if (!coupled_.empty()) charge_transfer(vel_, vel_old_, s.effective_flip_ratio(), ledger_);
    grid_to_particles_and_advect(vel_, vel_old_, s.effective_flip_ratio(), dt, s.advection, grid_,
                                 particles_, solids_.empty() ? nullptr : &start_);
                                                                           clock.lap(Stage::G2P);
    // The liquid in a source moves with it exactly, so what leaves it is its velocity times
    // its outflow area (the grid's velocity blends in the faster stream just outside).
    if (!placed_sources_.empty()) {
        move_with_sources(in_sources_, dt, particles_);
        clock.lap(Stage::Sources);
    }
    st.escaped = guard_escaped(reach, dt);
    const PushOutStats po = push_out_of_solids(grid_, 1e-3 * grid_.dx, particles_, scene_.sides,
                                               &solids_, solids_.empty() ? nullptr : &start_,
                                               coupled_.empty() ? nullptr : &push_impulses_);
    if (!coupled_.empty()) {
        for (Vec3d& j : push_impulses_) j *= particle_mass();
        charge_push_out(push_impulses_, ledger_);
    }
    st.pushed = po.pushed;
    st.removed = po.removed;
    {
        // Both guards in one parallel pass: particles not finite, and particles outside.
        struct Bad {
            size_t non_finite = 0, outside = 0;
        };
        const FloatBox box(grid_.origin, grid_.max_corner());
        const Particles& q = particles_;
        const Bad bad = parallel_reduce_chunks(
            q.size(), 16384, Bad{},
            [&](size_t b, size_t e) {
                Bad c;
                // One branch-free pass (it vectorizes): finite position and velocity, and
                // inside the box.
                const float *x = q.x.data(), *y = q.y.data(), *z = q.z.data();
                const float *vx = q.vx.data(), *vy = q.vy.data(), *vz = q.vz.data();
                unsigned finite = 0, in = 0;  // counts of this chunk (at most 16384)
                for (size_t i = b; i < e; ++i) {
                    finite += finite_bit(x[i]) & finite_bit(y[i]) & finite_bit(z[i]) & finite_bit(vx[i]) &
                              finite_bit(vy[i]) & finite_bit(vz[i]);
                    in += box.contains(x[i], y[i], z[i]);
                }
                c.non_finite = (e - b) - finite;
                c.outside = (e - b) - in;
                if (q.affine_enabled()) {  // APIC: recounted with the affine channels
                    c.non_finite = 0;
                    for (size_t i = b; i < e; ++i) c.non_finite += !particle_is_finite(q, i);
                }
                return c;
            },
            [](Bad a, Bad b) { return Bad{a.non_finite + b.non_finite, a.outside + b.outside}; });
        if (bad.non_finite > 0)
            fail("g2p", std::to_string(bad.non_finite) +
                            " particles have a non-finite (NaN or Inf) position or velocity after the transfer and advection");
        if (bad.outside > 0) fail("pushout", std::to_string(bad.outside) + " particles are outside the domain after the push-out");
    }
                                                                           clock.lap(Stage::PushOut);
    // Sinks drain what reached them.
    if (!scene_.sinks.empty()) {
        st.drained = drain_sinks(place_sinks(scene_.sinks, time_ + dt, grid_), particles_);
        clock.lap(Stage::Sources);
    }
    // The tracked surface moves with the same divergence-free velocity as the particles.
    if (scene_.solver.level_set.surface_tolerance > 0) {
        // Narrow band: its interior first, from the surface as it was (band_surface).
        if (narrow_band()) {
            band_surface(surface_, deep_phi_, grid_, surface_tmp_);
            advect_surface_phi(surface_tmp_, vel_, dt, grid_, deep_phi_, /*inside=*/true);
        }
        advect_surface_phi(surface_, vel_, dt, grid_, surface_tmp_);
        surface_.swap(surface_tmp_);
        // The advection's smoothing takes volume; the surface gives it back along its normal.
        if (tracked_target_ >= 0) hold_tracked_volume(surface_, tracked_target_, grid_, tracked_open());
        clock.lap(Stage::LevelSet);
    }
    // Narrow band: the band where the surface now is, and the deep liquid's velocity carried
    // through itself for the next substep.
    if (narrow_band()) {
        update_band();
        carried_speed_ = carry_grid_velocity(vel_, dt, band_, grid_, carried_);
        if (band_attr_.mask) carry_band_attributes(band_attr_, vel_, dt, band_, grid_, band_attr_tmp_);
        clock.lap(Stage::Advect);
    }
    if (particles_.has(kAttrAge)) {
        float* age = particles_.age.data();
        const float step = float(dt);
        parallel_for_each(particles_.size(), [&](size_t i) { age[i] += step; }, 1 << 16);
    }
    time_ += dt;
    last_dt_ = dt;
    if (!coupled_.empty()) finish_bodies();
    return st;
}

void Simulation::place_bodies() {
    coupled_.clear();
    body_placed_.clear();
    for (size_t o = 0; o < scene_.obstacles.size(); ++o) {
        Obstacle& ob = scene_.obstacles[o];
        if (!ob.rigid()) continue;
        RigidBodyState& b = ob.motion.body;
        b.t0 = time_;
        CoupledBody c;
        c.obstacle = o;
        coupled_.push_back(c);
        body_placed_.push_back(b);
    }
}

void Simulation::accelerate_bodies(double dt) {
    for (size_t i = 0; i < coupled_.size(); ++i) {
        Obstacle& ob = scene_.obstacles[coupled_[i].obstacle];
        const RigidBodySpec& spec = ob.motion.rigid;
        RigidBodyState& b = ob.motion.body;
        // The solid grid holds the body's velocity at the substep's start, as the liquid's
        // saved velocity does (the FLIP change near it is then the body's change). Gravity and
        // the torque-free precession act now, before the pressure, which corrects the
        // right-hand side for them (CoupledBody::dv).
        b.v += scene_.gravity * dt;
        b.w += gyroscopic_step(spec, b, dt);
        constrain(spec, b.v, b.w);
        CoupledBody& c = coupled_[i];
        c.center = b.x + body_placed_[i].v * (0.5 * dt);  // where the solid grid placed it
        c.inverse = inverse_mass(spec, b.q);
        c.dv = b.v - body_placed_[i].v;
        c.dw = b.w - body_placed_[i].w;
    }
}

void Simulation::add_body_changes(const std::vector<std::array<double, 6>>& changes) {
    for (size_t b = 0; b < changes.size() && b < coupled_.size(); ++b) {
        Obstacle& ob = scene_.obstacles[coupled_[b].obstacle];
        RigidBodyState& s = ob.motion.body;
        s.v += Vec3d(changes[b][0], changes[b][1], changes[b][2]);
        s.w += Vec3d(changes[b][3], changes[b][4], changes[b][5]);
        constrain(ob.motion.rigid, s.v, s.w);
    }
}

namespace {
// A static or prescribed obstacle as a contact partner: its SDF and velocity at the substep's end.
struct ObstacleAt {
    const Obstacle* o;
    RigidTransform at, before;
    double dt, t;  ///< the substep, and its end
};
double obstacle_phi(const void* c, const Vec3d& p) {
    const ObstacleAt& a = *static_cast<const ObstacleAt*>(c);
    if (a.o->deforming()) return a.o->shape.sequence->phi(p, a.t);
    return a.o->shape.sdf(a.at.inverse_apply(p));
}
Vec3d obstacle_velocity(const void* c, const Vec3d& p) {
    const ObstacleAt& a = *static_cast<const ObstacleAt*>(c);
    if (a.o->deforming()) return a.o->shape.sequence->surface_velocity(p, a.t);
    if (a.o->motion.kind == MotionKind::Static || !(a.dt > 0)) return {};
    return (p - a.before.apply(a.at.inverse_apply(p))) / a.dt;
}
}  // namespace

constexpr int kContactSweeps = 6;

bool Simulation::contact_bodies(double dt) {
    // Each body where it ends the substep with its new velocity: the walls, the obstacles and
    // the other bodies it would reach into push it back and take its approach
    // (geometry/rigid_body.h).
    std::vector<RigidBodyState> end;
    for (const CoupledBody& c : coupled_) {
        const RigidBodyState& s = scene_.obstacles[c.obstacle].motion.body;
        RigidBodyState e = s;
        e.x = s.x + s.v * dt;
        e.q = normalized(quat_from_rotation_vector(s.w * dt) * s.q);
        end.push_back(e);
    }
    std::vector<ObstacleAt> fixed;
    for (const Obstacle& o : scene_.obstacles)
        if (!o.rigid()) fixed.push_back({&o, o.motion.at(time_ + dt, o.pivot), o.motion.at(time_, o.pivot), dt, time_ + dt});
    // Gauss-Seidel over the contacts: a body pressed against another that rests on the floor
    // needs the floor's answer passed on, so every contact is met again a few times.
    for (int sweep = 0; sweep < kContactSweeps; ++sweep)
    for (size_t b = 0; b < coupled_.size(); ++b) {
        const Obstacle& ob = scene_.obstacles[coupled_[b].obstacle];
        collide_with_walls(ob.shape, ob.motion.rigid, grid_.origin, grid_.max_corner(), end[b]);
        for (const ObstacleAt& f : fixed) {
            Vec3d lo, hi, blo, bhi;  // (a plane's bounds are infinite: always near)
            f.o->shape.bounds(lo, hi);
            ob.shape.bounds(blo, bhi);
            // The obstacle's bounds over its motion, against a sphere about the body.
            const double reach = 0.5 * length(bhi - blo) + length(end[b].x - scene_.obstacles[coupled_[b].obstacle].motion.body.x);
            bool near = true;
            if (f.o->deforming()) { lo = f.o->shape.sequence->lo; hi = f.o->shape.sequence->hi; }
            if (!f.o->moves() || f.o->deforming())
                for (int a = 0; a < 3; ++a) near = near && end[b].x[a] + reach >= lo[a] && end[b].x[a] - reach <= hi[a];
            if (!near) continue;
            ContactOther other{&f.o->shape, nullptr, nullptr, obstacle_phi, obstacle_velocity, &f};
            collide_with(ob.shape, ob.motion.rigid, end[b], other);
        }
        for (size_t c = b + 1; c < coupled_.size(); ++c) {
            const Obstacle& oc = scene_.obstacles[coupled_[c].obstacle];
            Vec3d lo, hi, clo, chi;
            ob.shape.bounds(lo, hi);
            oc.shape.bounds(clo, chi);
            if (length(end[b].x - end[c].x) > 0.5 * (length(hi - lo) + length(chi - clo))) continue;
            ContactOther other{&oc.shape, &oc.motion.rigid, &end[c]};
            collide_with(ob.shape, ob.motion.rigid, end[b], other);
        }
    }
    // The walls last: nothing may leave the domain.
    for (size_t b = 0; b < coupled_.size(); ++b) {
        const Obstacle& ob = scene_.obstacles[coupled_[b].obstacle];
        collide_with_walls(ob.shape, ob.motion.rigid, grid_.origin, grid_.max_corner(), end[b]);
    }
    bool changed = false;
    body_end_.clear();
    for (size_t b = 0; b < coupled_.size(); ++b) {
        RigidBodyState& s = scene_.obstacles[coupled_[b].obstacle].motion.body;
        // A push back alone changes where the body goes, so it counts too.
        changed = changed || end[b].v != s.v || end[b].w != s.w || end[b].x != s.x + s.v * dt;
        s.v = end[b].v;
        s.w = end[b].w;
        body_end_.push_back(end[b].x);
    }
    return changed;
}

void Simulation::move_bodies(double dt) {
    body_velocity_.clear();
    for (size_t b = 0; b < coupled_.size(); ++b) {
        RigidBodyState& s = scene_.obstacles[coupled_[b].obstacle].motion.body;
        body_velocity_.push_back(s.v);
        // Over this substep it moves from its start to its end (v includes the push back).
        if (dt > 0) s.v = (body_end_[b] - s.x) / dt;
    }
    solids_ = SolidStep(scene_.obstacles, time_, dt);
}

void Simulation::finish_bodies() {
    for (size_t b = 0; b < coupled_.size(); ++b) {
        RigidBodyState& s = scene_.obstacles[coupled_[b].obstacle].motion.body;
        const double h = time_ - s.t0;
        s.x = s.x + s.v * h;
        s.q = normalized(quat_from_rotation_vector(s.w * h) * s.q);
        s.t0 = time_;
        s.v = body_velocity_[b];
        // What the particles beside it did not receive, or received from it (body_ledger.h).
        if (b < ledger_.owed.size()) {
            s.v += coupled_[b].inverse.linear * ledger_.owed[b];
            constrain(scene_.obstacles[coupled_[b].obstacle].motion.rigid, s.v, s.w);
        }
    }
    body_velocity_.clear();
}

std::vector<BodyRow> Simulation::bodies() const {
    std::vector<BodyRow> rows;
    for (size_t o = 0; o < scene_.obstacles.size(); ++o)
        if (scene_.obstacles[o].rigid()) rows.push_back({o, scene_.obstacles[o].motion.body});
    return rows;
}

ViscosityStats Simulation::apply_viscous_step(double dt) {
    const SolverSettings& s = scene_.solver;
    if (uniform_viscosity_) {
        if (mu_.size() != grid_.n) mu_.resize(grid_.n, float(viscosity_of_.front()));
    } else {
        flipsim::cell_viscosity(bins_, particles_, viscosity_of_, grid_, mu_, mu_tmp_);
    }
    ViscosityParams vp;
    vp.dt = dt;
    vp.density = s.density;
    vp.tolerance = s.viscosity_tolerance;
    vp.max_iterations = s.viscosity_max_iterations;
    ViscosityStats vs;
    // The rigid bodies' velocities are solved for with the liquid's (viscosity.h ViscousBody),
    // from where the pressure left them.
    ViscousBodies vb;
    std::vector<int> body_of(scene_.obstacles.size(), -1);
    for (size_t b = 0; b < coupled_.size(); ++b) {
        const Obstacle& ob = scene_.obstacles[coupled_[b].obstacle];
        const RigidBodySpec& spec = ob.motion.rigid;
        ViscousBody body;
        body.center = coupled_[b].center;
        for (int a = 0; a < 3; ++a) body.mass_linear.m[a][a] = spec.mass.mass;  // the identity's off-diagonal zeros
        const Mat3 R = rotation_of(ob.motion.body.q);
        body.mass_angular = R * spec.mass.inertia * R.transposed();
        for (int a = 0; a < 3; ++a) {
            body.fixed[a] = spec.fixed_axes[a];
            body.fixed[3 + a] = spec.fixed_rotation[a];
        }
        body.v = ob.motion.body.v;
        body.w = ob.motion.body.w;
        vb.bodies.push_back(body);
        body_of[coupled_[b].obstacle] = int(b);
    }
    vb.owner = [&](const Vec3d& p) {
        const int o = solids_.nearest_index(p, SolidStep::kSamples / 2);
        return o < 0 ? -1 : body_of[size_t(o)];
    };
    // The bodies hold the liquid beside them (no slip: the shear acts on them; free slip let a
    // ball sink at twice the Stokes speed, and not as 1/μ): the stress samples in their outer
    // shell (cell centres less than 1.5 dx inside) are kept, with their closed faces moving
    // with them. Static obstacles stay free slip (stages/friction.h holds the liquid there).
    const Array3<float>* solid_phi = &solid_.center_phi;
    if (!coupled_.empty()) {
        viscous_solid_ = solid_.center_phi;
        const float shell = float(1.5 * grid_.dx);
        for (const CoupledBody& c : coupled_) {
            Vec3d blo, bhi;
            solids_.bounds(c.obstacle, blo, bhi);
            const Index3 lo = grid_.cell_of(blo), hi = grid_.cell_of(bhi);
            parallel_rows(hi.y - lo.y + 1, hi.z - lo.z + 1, [&](int jj, int kk) {
                const int j = lo.y + jj, k = lo.z + kk;
                for (int i = lo.x; i <= hi.x; ++i) {
                    float& phi = viscous_solid_(i, j, k);
                    if (!(phi < 0.0f) || phi <= -shell) continue;
                    const Vec3d p = grid_.cell_center(i, j, k);
                    if (solids_.nearest_index(p, SolidStep::kSamples / 2) == int(c.obstacle)) phi = shell;
                }
            });
        }
        solid_phi = &viscous_solid_;
    }
    // The solve is a few hundred short loops, as the pressure's: one team for them all.
    with_team([&] {
        vs = apply_viscosity(surface_, mu_, solid_.weights, solid_.has_obstacles ? solid_phi : nullptr, grid_, vp, viscosity_,
                             vel_, coupled_.empty() ? nullptr : &vb);
    });
    if (!coupled_.empty()) {
        std::vector<std::array<double, 6>> changes;
        for (const ViscousBody& body : vb.bodies) changes.push_back({body.dv.x, body.dv.y, body.dv.z, body.dw.x, body.dw.y, body.dw.z});
        add_body_changes(changes);
    }
    if (!vs.converged) {
        char what[320];
        std::snprintf(what, sizeof what,
                      "the viscosity solve did not converge: relative residual %.3g after %d iterations, tolerance %.3g "
                      "(raise solver.viscosity.max_iterations)",
                      vs.residual, vs.iterations, s.viscosity_tolerance);
        fail("viscosity", what);
    }
    return vs;
}

void Simulation::emit(double dt, SubstepStats& st) {
    placed_sources_ = place_sources(sources_, time_, dt, grid_);
    if (placed_sources_.empty()) return;
    const SolverSettings& s = scene_.solver;
    SeedParams sp;
    sp.particles_per_cell = s.particles_per_cell;
    sp.seed = s.seed;
    sp.jitter = s.jitter;
    const EmitCounts ec = emit_from_sources(placed_sources_, grid_, sp, solids_.empty() ? nullptr : &solids_, particles_,
                                            emitted_from_, emit_scratch_);
    // The new particles (the last ones): their source's index and colour, age 0, fresh ids.
    const size_t first = particles_.size() - emitted_from_.size();
    const uint32_t liquids = uint32_t(scene_.liquids.size());
    for (size_t k = 0; k < emitted_from_.size() && particles_.attributes() != 0; ++k) {
        const size_t i = first + k;
        const uint32_t src = placed_sources_[emitted_from_[k]].index;
        if (particles_.has(kAttrSource)) particles_.source[i] = liquids + src;
        if (particles_.has(kAttrColor)) {
            const std::optional<Vec3d>& c = sources_[src].color;
            for (int a = 0; a < 3; ++a) particles_.color[a][i] = float(c ? (*c)[a] : kDefaultColor[a]);
        }
    }
    number_new_particles(first);
    for (size_t r = 0; r < placed_sources_.size(); ++r)
        (placed_sources_[r].index >= inflow_from_ ? st.inflow : st.emitted) += ec.net[r];
    measured_ = false;  // the bins are of the particles before
}

void Simulation::fill_state_stats(FrameStats& f) {
    StageClock clock(f.ms);
    classify(clock, true);
    measured_ = true;  // bins, labels and fractions describe the particles as they are
    f.frame = frame_;
    f.time = time_;
    f.particles = particles_.size();
    f.particle_volume = particle_volume();
    f.fluid_cells = size_t(std::count(labels_.span().begin(), labels_.span().end(), uint8_t(kFluid)));
    f.liquid_volume = liquid_volume(fraction_, grid_, volume_open());
    f.kinetic_energy = kinetic_energy(particles_, particle_mass());
    if (narrow_band()) f.kinetic_energy += deep_kinetic_energy(band_, vel_, grid_, scene_.solver.density);
    f.max_speed = max_speed(particles_);
    f.inside_solids = count_inside_solids(particles_, solids_);
    if (count_non_finite(particles_) > 0)
        throw GuardError(frame_, substep_in_frame_, "frame statistics", "a particle position or velocity is not finite (NaN or Inf)");
}

FrameStats Simulation::measure() {
    FrameStats f;
    const auto t0 = std::chrono::steady_clock::now();
    fill_state_stats(f);
    f.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return f;
}

FrameStats Simulation::advance_frame() {
    refuse_before_restore();
    const auto t0 = std::chrono::steady_clock::now();
    if (particles_edited_) accept_particles("particles()", false);
    FrameStats f;
    const double fps = scene_.output.fps;
    const double frame_dt = 1.0 / fps;
    const double t_end = double(frame_ + 1) / fps;
    const SolverSettings& s = scene_.solver;
    if (s.volume_correction) measure_volume_targets(f);
    int count = 0;
    bool ended = false;
    while (true) {
        const double remaining = t_end - time_;
        if (remaining <= 1e-9 * frame_dt) break;
        if (stop_requested()) throw StopRequested();
        substep_in_frame_ = count + 1;
        double dt;
        double umax = speed_bound();
        if (!s.fixed_dt) {
            const size_t runaway = guard_runaway(remaining, s.max_substeps - count, umax);
            if (runaway > 0) umax = speed_bound();
            f.runaway += runaway;
        }
        if (s.fixed_dt) {
            dt = std::min(*s.fixed_dt, remaining);
        } else {
            dt = cfl_dt(umax);
            const int left = s.max_substeps - count;
            // Never exceed max_substeps: the remaining steps must cover the rest of the frame.
            dt = left <= 1 ? remaining : std::max(dt, remaining / left);
            // Avoid a sliver step at the end of the frame: split the last two evenly.
            if (dt < remaining && dt > 0.5 * remaining && left > 1) dt = 0.5 * remaining;
            dt = std::min(dt, remaining);
        }
        const uint64_t upkeeps_before = upkeep_count(time_);
        const SubstepStats st = substep(dt, escape_reach(umax, dt));
        ++count;
        const bool last = dt >= remaining;
        f.ms += st.ms;
        f.pressure_iterations = std::max(f.pressure_iterations, st.pressure.iterations);
        f.viscosity_iterations = std::max(f.viscosity_iterations, st.viscosity.iterations);
        f.pressure_residual = std::max(f.pressure_residual, st.pressure.residual);
        f.pressure_converged = f.pressure_converged && st.pressure.converged;
        f.max_divergence = st.max_divergence;
        f.pushed += st.pushed;
        f.removed += st.removed;
        f.runaway += st.escaped;
        f.emitted += st.emitted;
        f.inflow += st.inflow;
        f.drained += st.drained;
        // The volume to hold follows the flow: what the sources and inflow sides added, less
        // what the sinks and the open sides took.
        add_to_volume_targets(st.emitted + st.inflow - int64_t(st.removed + st.drained));
        if (last || t_end - time_ <= 1e-9 * frame_dt) {
            time_ = t_end;  // land exactly on the frame time
            ++frame_;
            ended = true;
        }
        const uint64_t upkeeps = upkeep_count(time_);
        if (upkeeps > upkeeps_before) upkeep(upkeeps, f);
        if (ended) break;
    }
    if (!ended) {  // no substep was needed: the frame was over within the tolerance
        time_ = t_end;
        ++frame_;
    }
    f.substeps = count;
    fill_state_stats(f);
    f.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return f;
}

void Simulation::hold_pressure() {
    if (pressure_held_) return;
    const double scale = pressure_scale(grid_, project_params(last_dt_));  // as pressure_field scales it
    const size_t m = project_.system.size();
    held_pressure_cells_.assign(project_.system.cell_of_unknown.begin(), project_.system.cell_of_unknown.begin() + ptrdiff_t(m));
    resize_tight(held_pressure_, m);
    for (size_t u = 0; u < m; ++u) held_pressure_[u] = float(project_.pressure[u] * scale);
    pressure_held_ = true;
}

Array3<float> Simulation::pressure() const {
    if (!pressure_held_) return pressure_field(project_, grid_, project_params(last_dt_));
    Array3<float> p(grid_.n, 0.0f);
    for (size_t u = 0; u < held_pressure_cells_.size(); ++u) p[held_pressure_cells_[u]] = held_pressure_[u];
    return p;
}

std::vector<uint32_t> Simulation::pressure_cells() const {
    if (pressure_held_) return held_pressure_cells_;
    return {project_.system.cell_of_unknown.begin(), project_.system.cell_of_unknown.begin() + ptrdiff_t(project_.system.size())};
}

uint64_t Simulation::upkeep_count(double t) const {
    // The upkeep times k / rate that t has reached; the tolerance makes t = k / rate (a frame
    // time at the same rate, computed the same way) count as reached.
    return uint64_t(std::floor(t * scene_.solver.upkeep_rate + 1e-7));
}

void Simulation::upkeep(uint64_t index, FrameStats& f) {
    // Particle upkeep at fixed simulated times (density drift is slow): the volume correction,
    // then the density control, last, so that the particles the frame statistics see are within
    // its bounds whenever the upkeep ran at the frame's end.
    const SolverSettings& s = scene_.solver;
    const Array3<float>* open = solid_.has_obstacles ? &solid_.open : nullptr;
    measured_ = false;  // both move or replace particles
    if (s.volume_correction) {
        StageClock clock(f.ms);
        // The measurement is part of the correction's cost: bins, labels and the volume
        // fractions only (the frame statistics redo the rest after the correction).
        bin_particles(particles_, grid_, bins_, bin_scratch_);
        // The band where the last substep left it, filled before it is measured.
        if (narrow_band()) maintain_band_particles();
        label_cells(bins_, grid_, labels_, &fill_, s.particles_per_cell, open);
        if (narrow_band()) label_grid_liquid(band_, labels_);
        build_liquid_phi(particles_, bins_, labels_, grid_, s.level_set, s.particles_per_cell, phi_, &fraction_);
        DensityCorrectionParams dp;
        dp.particles_per_cell = s.particles_per_cell;
        dp.volume_error = volume_target_ - liquid_volume(fraction_, grid_, volume_open());
        hold_pressure();  // the correction solves in the projection's system
        // Binning's scratch is idle until the next bin: its 12 B a particle and 13 B a cell
        // serve the correction (the run's peak) instead. The next bin allocates and fills it
        // again, twice an upkeep (0.7 GB at 256³, mapped afresh: a few % of a frame's time).
        bin_scratch_.release();
        correct_particle_density(grid_, solid_.weights, dp, bins_, density_, particles_, open,
                                 solids_.empty() ? nullptr : &solids_, narrow_band() ? &band_ : nullptr);
        density_.release();
        const PushOutStats po = push_out_of_solids(grid_, 1e-3 * grid_.dx, particles_, scene_.sides, &solids_);
        f.pushed += po.pushed;
        f.removed += po.removed;
        add_to_volume_targets(-int64_t(po.removed));
        clock.lap(Stage::Density);
    }
    if (s.density_control) {
        const auto tc = std::chrono::steady_clock::now();
        bin_particles(particles_, grid_, bins_, bin_scratch_);
        bin_scratch_.release();  // as above: the particles it adds take the room
        label_cells(bins_, grid_, labels_, nullptr, s.particles_per_cell, open);
        DensityControlParams dc;
        dc.min_particles = s.resolved_min_particles();
        dc.max_particles = s.resolved_max_particles();
        dc.seed = s.seed;
        dc.step = index;  // the upkeep's own number, so its random draws differ from the last one's
        dc.interior_depth = 1.5 * grid_.dx;
        const DensityControlStats r =
            control_particle_density(grid_, dc, bins_, labels_, surface_, vel_, particles_, density_control_, open);
        number_new_particles(particles_.size() - r.reseeded);
        f.reseeded += r.reseeded;
        f.thinned += r.thinned;
        f.ms_density_control += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - tc).count();
    }
}

}  // namespace flipsim

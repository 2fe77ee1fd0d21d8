#include "flipsim/sim/memory_estimate.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "flipsim/core/heap.h"
#include "flipsim/core/parallel.h"

#include "flipsim/particles/seeding.h"

namespace flipsim {

namespace {

/// Bytes per cell of the solid grid (stages/solids.h): the face fractions; solid velocities
/// with an obstacle or an inflow side; open fractions and centre distances with an obstacle.
double solid_bytes_per_cell(const Scene& s) {
    const bool obstacles = !s.obstacles.empty(), solid_velocity = obstacles || s.sides.any_inflow();
    return 12 + (solid_velocity ? 12 : 0) + (obstacles ? 8 : 0);
}

/// Bytes per cell of the solver's grids (see the list in estimate_memory).
double grid_bytes_per_cell(const Scene& s) {
    const bool obstacles = !s.obstacles.empty();
    // The constrain step's and friction's copy of the velocity: with obstacles, or friction on
    // the domain's sides.
    const bool velocity_copy = obstacles || s.domain_friction > 0;
    double per_cell = 24 + 8 + 1 + 12 + 4 + solid_bytes_per_cell(s) + 8 + 12 + (s.solver.volume_correction ? 26 : 0) +
                      (velocity_copy ? 12 : 0) + (obstacles ? 4 : 0);
    if (s.solver.pressure_solver == PressureSolverKind::Mgpcg) per_cell += 50;
    // The volume correction solves with the pressure's multigrid (DensityScratch::shared_multigrid);
    // with MIC(0) for the pressure it builds that hierarchy alone (it takes MGPCG whatever the
    // pressure solver).
    if (s.solver.volume_correction && s.solver.pressure_solver != PressureSolverKind::Mgpcg) per_cell += 50;
    if (s.solver.pressure_warm_start) per_cell += 8;
    // Viscosity (stages/viscosity.h) on the whole grid: face mass and preconditioner (2 × 12),
    // stress weights (4 + 12), the four CG vectors (4 × 24), the stresses (24 + 24), the cells'
    // viscosity and its scratch (8).
    bool viscous = false;
    for (const LiquidSource& l : s.liquids) viscous = viscous || l.viscosity > 0;
    for (const Source& src : s.sources) viscous = viscous || src.viscosity > 0;
    for (const auto& axis : s.sides.inflow)
        for (const InflowSide& in : axis) viscous = viscous || (in.on && in.viscosity > 0);
    if (viscous) per_cell += 24 + 16 + 96 + 48 + 8;
    // Rigid bodies: P2G's weight sums for the bodies' ledger (stages/body_ledger.h).
    bool rigid = false;
    for (const Obstacle& o : s.obstacles) rigid = rigid || o.rigid();
    if (rigid) per_cell += 12;
    return per_cell;
}

/// The surface builder's voxels of a slab of cells (surface/surface.cpp): a float a voxel for
/// 8 / gcd(8, s) cells along z, one slab a thread at a time (as many as there are slabs).
double surface_slab_bytes(const Scene& s) {
    const int scale = s.output.surface.resolution_scale;
    const Index3 n = s.grid().n;
    const int cells = 8 / std::gcd(8, scale);
    const double slabs = std::min(double(detail::arena_threads()), std::ceil(double(n.z) / cells));
    return 4.0 * slabs * double(n.x * scale) * double(n.y * scale) * double(cells * scale);
}

/// The surface output's structures kept between frames and those that grow with the surface's
/// area (its tree, the mesher's buffers, the mesh and its file bytes): fitted in
/// estimate_memory's comment.
double surface_area_bytes(const Scene& s) {
    const Index3 n = s.grid().n;
    const double side = double(std::max({n.x, n.y, n.z})) * double(s.output.surface.resolution_scale);
    return 16.0 * 1024 * 1024 + 200.0 * side * side;
}

}  // namespace

double memory_lower_bound(const Scene& s) {
    const double cells = double(s.grid().cell_count());
    double surface = 0;
    if (s.output.surface.enabled || s.output.vdb) {  // estimate_memory's surface terms that need no particle count
        surface = surface_slab_bytes(s) + surface_area_bytes(s);
    }
    return kHeapSlack * (grid_bytes_per_cell(s) * cells + surface) + 36.0 * 1024 * 1024;
}

double attribute_bytes(uint32_t attributes, bool in_file) {
    double b = 0;
    for (uint32_t bit : {uint32_t(kAttrAge), uint32_t(kAttrId), uint32_t(kAttrSource)}) b += (attributes & bit) ? 4 : 0;
    if (attributes & kAttrColor) b += in_file ? 3 : 12;  // uchar red green blue in the file, 3 floats in memory
    return b;
}

double estimate_output_bytes(const Scene& s, size_t particles, int frames) {
    const GridSpec g = s.grid();
    const double n = double(std::max({g.n.x, g.n.y, g.n.z})) * s.output.surface.resolution_scale;
    double per_frame = 0;
    // An OpenVDB Points file holds at most 6 B of position, 12 (or 6) of velocity, 36 of affine and
    // the attributes (id as 8 B, colour as 12) before its compression, and about 1.2 KiB a leaf.
    if (s.output.particles && s.output.particle_format == ParticleFormat::Vdb)
        per_frame += ((s.output.particle_half_velocity ? 12.0 : 18.0) + (s.output.particle_affine ? 36.0 : 0.0) +
                      attribute_bytes(s.output.particle_attributes, false) + ((s.output.particle_attributes & kAttrId) ? 4.0 : 0.0)) *
                         double(particles) + 1200.0 * double(g.cell_count()) / 512.0 + 4096;
    else if (s.output.particles)
        per_frame += ((s.output.particle_affine ? 60.0 : 24.0) + attribute_bytes(s.output.particle_attributes, true)) * double(particles) + 512;
    if (s.output.surface.enabled) per_frame += 400.0 * n * n;
    if (s.output.vdb) per_frame += 240.0 * n * n + 13.0 * double(g.cell_count());
    if (s.output.preview.enabled) per_frame += 1.5 * s.output.preview.width * s.output.preview.height;
    const double checkpoints = 2.0 * ((s.solver.apic() ? 65.0 : 29.0) + attribute_bytes(s.output.particle_attributes, false)) *
                                   double(particles) + 2.0 * 12.0 * double(g.cell_count());
    return per_frame * double(frames + 1) + checkpoints + 1.0 * 1024 * 1024;
}

MemoryEstimate estimate_memory(const Scene& s) {
    MemoryEstimate e;
    const GridSpec g = s.grid();
    const bool obstacles = !s.obstacles.empty();
    SeedParams sp;
    sp.particles_per_cell = s.solver.particles_per_cell;
    sp.seed = s.solver.seed;
    sp.jitter = s.solver.jitter;
    const SolidStep solids(s.obstacles, 0.0, 0.0);
    e.particles = count_seeded(s.liquids, g, sp, &solids);
    e.cells = g.cell_count();
    // Liquid spreads out (splashes, thin sheets): allow half again as many cells as were seeded.
    e.liquid_cells = std::min(e.cells, size_t(1.5 * double(e.particles) / s.solver.particles_per_cell) + 1);

    // Per particle: 6 float channels (24 B); binning's cell index, order and channel scratch
    // (12 B); density control's keep flags (1 B); start positions for the sweep against
    // obstacles or through sources (12 B); APIC's nine affine channels (36 B); the attributes
    // (age, id, source 4 B each, colour 12 B).
    const double affine = s.solver.apic() ? 36 : 0;
    const double per_particle = 24 + affine + 12 + (s.solver.density_control ? 1 : 0) +
                                (obstacles || !s.sources.empty() || s.sides.any_inflow() ? 12 : 0) +
                                attribute_bytes(s.output.particle_attributes, false);
    // Per cell: velocity and saved velocity (24 B), valid flags and the extrapolation's
    // snapshots of them (6 B) and its near-solid scratch (2 B), labels (1 B), level set, volume
    // fraction and fill (12 B), bin offsets (4 B), the solid grid (face fractions 12 B; solid velocities 12 B with obstacles or an
    // inflow side; open volume and centre SDF 8 B with obstacles), the Poisson systems' cell-to-unknown maps (8 B; see the volume
    // correction's system below), the volume correction's labels, density, error, zero level
    // set, room, scratch, reach and surface flags (26 B, held during its call and freed after,
    // DensityScratch::release; its displacement's faces are the saved velocity's,
    // DensityScratch::shared_disp); the tracked surface and its advection output (8 B), pressure
    // and wet labels and the ballistic faces' scratch (4 B); with obstacles or domain friction the
    // constrain step's copy of the velocity (12 B); with obstacles the node SDF (4 B: built for
    // static obstacles too, once).
    // The multigrid preconditioner keeps levels over the unknowns' bounding box, which a splash
    // stretches to the whole grid, so they count as full-grid levels (about 40 B per finest cell in all,
    // and 10 B more where the fine level is stored colour-split: its link bits and the natural
    // arrays kept for the next build), which the volume correction shares;
    // the warm start keeps the last two pressures per cell.
    const double per_cell = grid_bytes_per_cell(s);
    // Per liquid cell: a Poisson system (unknown map, diagonal, 3 float couplings, 6 neighbour
    // indices, 6 float θ, region: 76 B), right-hand side and solution (16 B), CG vectors and the
    // MIC(0) factor (40 B); the volume correction's right-hand side and solution (16 B) and the
    // pressure kept aside while it borrows the pressure's system (8 B); a colour-split multigrid
    // keeps each unknown's slot (4 B). The correction builds in the pressure's system
    // (DensityScratch::shared_system), so it has none of its own. (It stayed counted, 76 B, while
    // the per-particle and per-unknown arrays grew to twice their size once their count first
    // grew: core/heap.h resize_tight keeps them within a sixteenth.)
    // Density control lists the cells it fills or thins (stages/reseed.h CellCount), with an
    // offset and a donor: 16 B a listed cell, and 8 B more while its blocks' lists are joined.
    // At most 736 of some 84,000 liquid cells were listed at once over the 64³ dam break's 60
    // frames; counted as a sixteenth of them (1 B). A run that thins most of its liquid at
    // once (a violent impact) would hold more, 24 B a listed cell at most.
    const double per_liquid = 76 + 16 + 40 + (s.solver.volume_correction ? 24 : 0) + (s.solver.density_control ? 1 : 0) +
                              (s.solver.pressure_solver == PressureSolverKind::Mgpcg ? 4 : 0);

    // Writing a particle frame streams the PLY 64 Ki particles at a time (io::write_particles_ply:
    // a few MB, whatever the count) beside the file name list and stream buffers (about 4 B a
    // particle; the whole PLY in memory, 24 B more, before). OpenVDB Points hold a sort slot and a
    // voxel offset (28 B), the grid's arrays (18 B, or 12 with half velocity; 36 B of affine,
    // 4 to 12 B per attribute) and the particles decoded back (24 B and the attributes).
    const bool vdb_points = s.output.particle_format == ParticleFormat::Vdb;
    const double per_particle_out =
        !s.output.particles ? 0
        : vdb_points        ? 28 + (s.output.particle_half_velocity ? 12 : 18) + (s.output.particle_affine ? 72 : 24) +
                           2 * attribute_bytes(s.output.particle_attributes, false) + 4
                            : 4.0;

    e.particle_bytes = (per_particle + per_particle_out) * double(e.particles);
    e.grid_bytes = per_cell * double(e.cells);
    e.solver_bytes = per_liquid * double(e.liquid_cells);
    // The binary links OpenVDB: about 35 MiB resident before the scene is read.
    e.fixed_bytes = 36.0 * 1024 * 1024;
    // Surfacing (src/surface) holds, while a frame is written: a float per voxel of the slabs of
    // cells being built (surface_slab_bytes), and near the surface the sparse tree, the
    // mesher's buffers, the mesh and its file bytes, which glibc keeps in the heap between
    // frames up to 32 MiB each (cli/main.cpp): 16 MiB and 200 B per (n·scale)², n the largest
    // resolution (surface_area_bytes). Fitted (2026-12-25, docs/performance.md "Each output's
    // share") to the default dam break with surface and VDB but no preview against nothing but
    // particles: 26, 35 and about 0 MiB more peak RSS at 64³ (60 frames), 96³ (40) and 128³
    // (40), since the copy's dropped velocities (below) make room for most of it. (It was
    // 4.5 kB per (n·scale)², fitted with every output on, so it held the preview's mesh too.)
    // Plus a cell index per particle and the cell-centred velocity at its active cells
    // (surface::CellVelocity: 16 B each, the liquid and a layer around it, counted as twice the
    // liquid cells; it was 13 B every cell, dense).
    if (s.output.surface.enabled || s.output.vdb) {
        // The tracked surface's blend: its copy (4 B; the blend reads it in place), the
        // curvature weights and their minimum (8 B) per cell.
        const double velocity_cells = std::min(double(e.cells), 2.0 * double(e.liquid_cells));
        e.surface_bytes = surface_slab_bytes(s) + surface_area_bytes(s) + 4.0 * double(e.particles) + 16.0 * velocity_cells +
                          12.0 * double(e.cells) + 8.0 * double(s.grid().n.y) * double(s.grid().n.z);
    }
    // The preview (src/render): the image and its samples (40 B a pixel), Embree's device and
    // its scene of the mesh (its vertices, triangles and BVH, beside the mesh the writer holds
    // while it draws), or of the particles when there is no surface: their points and the BVH
    // over them. Measured on the dam break (2026-12-25, docs/performance.md "Each output's
    // share"): the preview of the mesh took 61, 152 and 331 MiB of the peak RSS at 64³ (60
    // frames), 96³ (40) and 128³ (40) over the run with surface and VDB alone; its mesh is
    // the splash's, whose droplets finer grids resolve more of, so it grows with the liquid
    // rather than with the surface's area: 24 MiB and 250 B per estimated liquid cell (166,
    // 274 and 300 B measured). The preview of particles took 61, 120 and 273 MiB over nothing
    // but particles at 64³, 96³ and 128³ (20 frames): 24 MiB and 36 B a particle.
    if (s.output.preview.enabled)
        e.surface_bytes += 24.0 * 1024 * 1024 + 40.0 * double(s.output.preview.width) * double(s.output.preview.height) +
                           (s.output.surface.enabled ? 250.0 * double(e.liquid_cells) : 36.0 * double(e.particles));
    // Whitewater: two frames' fields read back (17 B a cell each), and its particles (29 B each
    // in the file, 29 in memory, a keep flag and the rows' new ones: 64 B) up to the cap.
    if (s.output.whitewater.enabled)
        e.surface_bytes += 34.0 * double(e.cells) + 64.0 * double(s.output.whitewater.max_particles);
    // `flipsim run` copies each frame's state (particles, tracked surface, pressure history:
    // 24 B a particle, 12 B a cell) once: the last good frame for the guards, which the
    // background writer writes the files of (checkpoints stream from it:
    // io::write_checkpoint_file). The next frame's copy goes into the same buffers once the
    // writer is done with them (runner/run.cpp refresh), so no second copy is taken beside it.
    // Where the writer's thread allocates from a malloc arena of its own (glibc's default),
    // the simulation's freed memory does not serve it: about one more state. With one arena
    // (core/heap.h: the CLI asks for it) that went: 30 MiB off the 64³ dam break's peak (a
    // state is 19) and 544 MiB off the 256³ one's (a state is 1,181). Measured with it, every
    // output, and the arrays grown tight: 248 MiB at 64³ over 60 frames, 617 MiB at 96³ over 40
    // frames, 5,932 MiB at 256³ over 2 frames.
    // Where the particle PLY holds the velocities and nothing later in the frame's job reads
    // them, they leave the copy once that file is written (runner/run.cpp velocities_leave_copy):
    // the writer then holds 12 B a particle less while it builds the surface, which is counted
    // as max(12 B a particle, the surface's bytes) beside the rest of the copy: the copy loses
    // as much as the surface output takes of that room, and keeps the rest (all of it when
    // there is no surface, so the label says where the bytes are).
    const bool drop_velocities = s.output.particles && s.output.particle_format == ParticleFormat::Ply &&
                                 (s.output.vdb || !s.output.surface.enabled) &&
                                 !(s.output.preview.enabled && !s.output.surface.enabled);
    // (With a malloc arena of the writer's own, the second state is the heap's artefact; the
    // dropped velocities, mapped buffers at the sizes that matter, leave it once.)
    const double dropped = drop_velocities ? std::min(12.0 * double(e.particles), e.surface_bytes) : 0.0;
    const double state = (24.0 + affine) * double(e.particles) + 12.0 * double(e.cells);
    e.snapshot_bytes = (one_heap_arena() ? 1.0 : 2.0) * state - dropped + 12.0 * 1024 * 1024;
    // The mesh obstacles, already read: a float per distance grid node, and a deforming mesh's
    // grid and vertices for every frame (kept for the run: frames × nodes × 4 B).
    for (const Obstacle& o : s.obstacles) {
        if (o.shape.sequence) {
            for (const auto& sdf : o.shape.sequence->sdf) e.mesh_bytes += 4.0 * double(sdf->phi.size());
            for (const auto& v : o.shape.sequence->vertices) e.mesh_bytes += 24.0 * double(v.size());
        } else if (o.shape.mesh) {
            e.mesh_bytes += 4.0 * double(o.shape.mesh->phi.size());
        }
    }
    // Allocator slack (the holes a heap keeps between blocks under 32 MiB) and the sixteenth
    // growing arrays keep spare (core/heap.h resize_tight): kHeapSlack on top.
    const double steady =
        kHeapSlack * (e.particle_bytes + e.grid_bytes + e.solver_bytes + e.surface_bytes + e.snapshot_bytes) + e.mesh_bytes;
    // Seeding holds per-row buffers (grown by doubling) and the final arrays at once.
    const double seeding = (72.0 + 3 * affine) * double(e.particles) + (solid_bytes_per_cell(s) + 12.0) * double(e.cells);
    e.peak_bytes = std::max(steady, seeding + e.mesh_bytes) + e.fixed_bytes;
    return e;
}

}  // namespace flipsim

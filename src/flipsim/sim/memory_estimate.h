/// @file sim/memory_estimate.h
/// What a scene will need before it runs (`flipsim run --dry-run`), so a user is not surprised
/// by running out of memory hours in. The particle count is exact (seeding is counted, not
/// stored); the liquid cell count is estimated from it. Both are those of the liquid at t = 0:
/// what sources and inflow sides add later is not known before the run. The byte counts per particle, per cell
/// and per liquid cell are those of the arrays the simulation allocates (listed in the .cpp),
/// plus 15 % for allocator slack. It is meant as an upper bound: against the measured peak RSS
/// of 64³ runs it reads 8-26 % high (tests/sim/memory_test.cpp checks a 48³ run).
#pragma once
#include <cstddef>

#include "flipsim/sim/scene.h"

namespace flipsim {

struct MemoryEstimate {
    size_t particles = 0;
    size_t cells = 0;
    size_t liquid_cells = 0;     ///< estimated: seeded cells, plus a margin for spreading
    double particle_bytes = 0;   ///< per-particle arrays (positions, velocities, sort scratch, output)
    double grid_bytes = 0;       ///< per-cell arrays (velocities, labels, level set, solids)
    double solver_bytes = 0;     ///< per-liquid-cell arrays (the Poisson systems, CG vectors)
    double surface_bytes = 0;    ///< a frame's surface output (dense fine level set, VDB tree, mesh) and preview
    double snapshot_bytes = 0;   ///< `flipsim run`'s copies of a frame's state (guards, background writer, checkpoint)
    double fixed_bytes = 0;      ///< program and its libraries (OpenVDB, TBB), thread stacks
    double mesh_bytes = 0;       ///< the mesh obstacles' distance grids (a deforming one's, every frame's) and vertices
    double peak_bytes = 0;       ///< the largest of seeding time and the steady state
};

MemoryEstimate estimate_memory(const Scene& scene);

/// What the estimate adds for the allocator on top of the arrays it counts: the holes a heap
/// keeps between blocks under 32 MiB (cli/main.cpp's mallopt) and the sixteenth growing arrays
/// keep spare (core/heap.h resize_tight). The default dam break at 128³ over 40 frames, nothing
/// but particles written, peaked at 950 and 1,049 MiB RSS in two runs, where heaptrack saw
/// 742 MiB live at most (the counted arrays: 818 MiB): 15 % had left the estimate below the
/// second run's peak.
inline constexpr double kHeapSlack = 1.2;

/// A lower bound on estimate_memory's peak_bytes that needs no particle count (the grids, the
/// surface output and the program alone): instant at any size, so a scene that cannot fit is
/// refused before the count, which takes a minute at 1024³.
double memory_lower_bound(const Scene& scene);

/// Bytes per particle of the attributes in `attributes` (ParticleAttribute bits): in memory, or
/// in a particle cache file (`in_file`: the colour as 3 uchar).
double attribute_bytes(uint32_t attributes, bool in_file);

/// The bytes a run's files will take on disk for `frames` frames with `particles` particles
/// (particle and surface frames, VDBs, previews, two checkpoints), an estimate fitted to the
/// 64³ dam break (6.5 MB of mesh and 3.9 MB of VDB a frame at 128² surface voxels of area).
double estimate_output_bytes(const Scene& scene, size_t particles, int frames);

}  // namespace flipsim

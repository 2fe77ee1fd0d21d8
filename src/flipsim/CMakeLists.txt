# The solver core: simulation stages only, no file formats (docs/architecture.md §4). Deps: oneTBB; Google Highway unless FLIPSIM_SIMD=OFF.
add_library(flipsim
  core/heap.cpp
  core/parallel.cpp
  core/timer.cpp
  simd/simd.cpp
  grid/sample.cpp
  grid/operators.cpp
  geometry/transform.cpp
  geometry/mesh.cpp
  geometry/mesh_sdf.cpp
  geometry/winding.cpp
  geometry/shapes.cpp
  geometry/obstacle.cpp
  geometry/rigid_body.cpp
  geometry/mesh_sequence.cpp
  particles/particles.cpp
  particles/binning.cpp
  particles/seeding.cpp
  stages/p2g.cpp
  stages/labels.cpp
  stages/level_set.cpp
  stages/forces.cpp
  stages/sources.cpp
  stages/color_diffusion.cpp
  stages/viscosity.cpp
  stages/surface_tension.cpp
  stages/boundary.cpp
  stages/extrapolate.cpp
  stages/project.cpp
  stages/bodies.cpp
  stages/friction.cpp
  stages/g2p.cpp
  stages/advect.cpp
  stages/push_out.cpp
  stages/solids.cpp
  stages/density_correction.cpp
  stages/surface.cpp
  stages/density_control.cpp
  stages/narrow_band.cpp
  stages/body_ledger.cpp
  stages/reseed.cpp
  pressure/poisson.cpp
  pressure/mic0_pcg.cpp
  pressure/multigrid.cpp
  sim/diagnostics.cpp
  sim/simulation.cpp
  sim/scene.cpp
  sim/memory_estimate.cpp
)
target_include_directories(flipsim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(flipsim PUBLIC TBB::tbb PRIVATE flipsim_warnings)
# The surface meshes' scalar kernel sums (level_set.cpp's kernel_sums_at, used with the kernels
# off) are a SIMD reduction; no OpenMP runtime is linked.
set_source_files_properties(stages/level_set.cpp PROPERTIES COMPILE_OPTIONS -fopenmp-simd)
# The vectorized particle kernels (simd/simd.h): Highway picks AVX-512, AVX2 or SSE4 at run time,
# so the baseline build needs no -march flags.
if(FLIPSIM_SIMD)
  find_package(HWY 1.0 REQUIRED)
  target_sources(flipsim PRIVATE simd/particle_kernels_hwy.cpp)
  # No contraction of a * b + c into FMAs behind the code's back: P2G's scatter must round like
  # the scalar reference (bitwise the same sums); the kernels ask for FMAs where they want them.
  # The scalar reference in stages/p2g.cpp too (add_rows_scalar), and the multigrid's scalar
  # sweeps beside its kernels, so a build with -march=native or on another architecture does
  # not fuse their products alone.
  set_source_files_properties(simd/particle_kernels_hwy.cpp stages/p2g.cpp pressure/multigrid.cpp
                              PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
  target_link_libraries(flipsim PRIVATE hwy::hwy)
  target_compile_definitions(flipsim PUBLIC FLIPSIM_HAVE_HWY=1)
endif()

# The solver core: simulation stages only, no file formats (DESIGN.md §4). Deps: oneTBB.
add_library(flipsim
  core/parallel.cpp
  core/timer.cpp
  grid/sample.cpp
  grid/operators.cpp
  geometry/transform.cpp
  geometry/mesh.cpp
  geometry/mesh_sdf.cpp
  geometry/shapes.cpp
  geometry/obstacle.cpp
  particles/particles.cpp
  particles/binning.cpp
  particles/seeding.cpp
  stages/p2g.cpp
  stages/labels.cpp
  stages/level_set.cpp
  stages/forces.cpp
  stages/boundary.cpp
  stages/extrapolate.cpp
  stages/project.cpp
  stages/g2p.cpp
  stages/advect.cpp
  stages/push_out.cpp
  stages/solids.cpp
  stages/density_correction.cpp
  stages/surface.cpp
  stages/density_control.cpp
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

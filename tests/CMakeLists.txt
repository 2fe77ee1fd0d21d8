find_package(GTest 1.12 REQUIRED CONFIG)
include(GoogleTest)

add_executable(flipsim_tests
  grid/grid_test.cpp
  geometry/geometry_test.cpp
  stages/transfer_test.cpp
  stages/advect_test.cpp
  stages/level_set_test.cpp
  stages/surface_test.cpp
  pressure/project_test.cpp
  sim/simulation_test.cpp
  sim/solids_test.cpp
  sim/rest_test.cpp
  sim/density_control_test.cpp
  sim/memory_test.cpp
  io/scene_json_test.cpp
  io/ply_test.cpp
  io/mesh_io_test.cpp
  cli/cli_test.cpp
)
target_link_libraries(flipsim_tests PRIVATE flipsim flipsim_io GTest::gtest_main flipsim_warnings)
target_compile_definitions(flipsim_tests PRIVATE
  FLIPSIM_BIN="$<TARGET_FILE:flipsim_cli>"
  FLIPSIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(flipsim_tests flipsim_cli)
gtest_discover_tests(flipsim_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS fast)

# Long runs, labelled "slow" (`ctest -LE slow` skips them; the default test command runs all).
add_executable(flipsim_slow_tests slow/volume_test.cpp)
target_link_libraries(flipsim_slow_tests PRIVATE flipsim flipsim_io GTest::gtest_main flipsim_warnings)
target_compile_definitions(flipsim_slow_tests PRIVATE FLIPSIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(flipsim_slow_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS slow TIMEOUT 900)

find_package(GTest 1.12 REQUIRED CONFIG)
include(GoogleTest)

add_executable(flipsim_tests
  core/parallel_test.cpp
  grid/grid_test.cpp
  geometry/geometry_test.cpp
  stages/transfer_test.cpp
  stages/advect_test.cpp
  stages/level_set_test.cpp
  stages/simd_test.cpp
  stages/apic_test.cpp
  stages/surface_test.cpp
  stages/viscosity_test.cpp
  stages/surface_tension_test.cpp
  stages/body_ledger_test.cpp
  pressure/project_test.cpp
  sim/simulation_test.cpp
  sim/solids_test.cpp
  sim/rest_test.cpp
  sim/density_control_test.cpp
  sim/memory_test.cpp
  sim/checkpoint_test.cpp
  sim/sources_test.cpp
  sim/viscosity_sim_test.cpp
  sim/bodies_test.cpp
  sim/narrow_band_test.cpp
  io/scene_json_test.cpp
  io/ply_test.cpp
  io/mesh_io_test.cpp
)
target_link_libraries(flipsim_tests PRIVATE flipsim flipsim_io nlohmann_json::nlohmann_json GTest::gtest_main flipsim_warnings)
target_compile_definitions(flipsim_tests PRIVATE FLIPSIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(flipsim_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS fast)
if(FLIPSIM_CORE_ONLY)
  return()
endif()

# The command line, run as a program.
add_executable(flipsim_cli_tests cli/cli_test.cpp cli/resume_cli_test.cpp cli/sweep_cli_test.cpp)
target_link_libraries(flipsim_cli_tests PRIVATE flipsim flipsim_io flipsim_runner GTest::gtest_main flipsim_warnings)
target_compile_definitions(flipsim_cli_tests PRIVATE
  FLIPSIM_BIN="$<TARGET_FILE:flipsim_cli>"
  FLIPSIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(flipsim_cli_tests flipsim_cli)
gtest_discover_tests(flipsim_cli_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS fast)

# The surface outputs (src/surface, OpenVDB) in their own binary: the solver core's tests above
# build and run without OpenVDB.
add_executable(flipsim_surface_tests surface/surface_test.cpp surface/particle_vdb_test.cpp cli/mesh_cli_test.cpp
               whitewater/whitewater_test.cpp)
# OpenVDB itself too: the particle cache test reads the files through OpenVDB's own API.
list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB)
find_package(OpenVDB REQUIRED)
target_link_libraries(flipsim_surface_tests PRIVATE flipsim flipsim_io flipsim_surface flipsim_whitewater OpenVDB::openvdb GTest::gtest_main
                      flipsim_warnings)
target_compile_definitions(flipsim_surface_tests PRIVATE FLIPSIM_BIN="$<TARGET_FILE:flipsim_cli>")
add_dependencies(flipsim_surface_tests flipsim_cli)
gtest_discover_tests(flipsim_surface_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS fast)

# The previews, figures and plots (src/render: Embree, stb; `flipsim plot` runs matplotlib).
add_executable(flipsim_render_tests render/render_test.cpp cli/render_cli_test.cpp)
target_link_libraries(flipsim_render_tests PRIVATE flipsim flipsim_io flipsim_surface flipsim_render GTest::gtest_main flipsim_warnings)
target_compile_definitions(flipsim_render_tests PRIVATE FLIPSIM_BIN="$<TARGET_FILE:flipsim_cli>")
add_dependencies(flipsim_render_tests flipsim_cli)
gtest_discover_tests(flipsim_render_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS fast)

# Long runs, labelled "slow" (`ctest -LE slow` skips them; the default test command runs all).
add_executable(flipsim_slow_tests slow/volume_test.cpp slow/sources_test.cpp slow/bodies_test.cpp slow/friction_test.cpp
               slow/deforming_test.cpp slow/stop_test.cpp)
target_link_libraries(flipsim_slow_tests PRIVATE flipsim flipsim_io GTest::gtest_main flipsim_warnings)
target_compile_definitions(flipsim_slow_tests PRIVATE FLIPSIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(flipsim_slow_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS slow TIMEOUT 900)

# The installed package (cmake --install) from a program outside the source tree.
if(NOT FLIPSIM_CORE_ONLY)
  add_test(NAME install.find_package
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install/check_install.sh ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/install_check)
  set_tests_properties(install.find_package PROPERTIES LABELS install TIMEOUT 600)
endif()

# The Python module (src/python) under pytest; without pybind11 or numpy the test fails saying so.
if(FLIPSIM_PYTHON_MODULE)
  add_test(NAME python.module
           COMMAND ${CMAKE_COMMAND} -E env PYTHONPATH=${PROJECT_BINARY_DIR}/python FLIPSIM_BIN=$<TARGET_FILE:flipsim_cli>
                   PYTHONDONTWRITEBYTECODE=1 ${FLIPSIM_PYTHON} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python)
elseif(NOT FLIPSIM_CORE_ONLY)
  add_test(NAME python.module COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/clients/missing.sh "the Python module (python3-pybind11 pybind11-dev python3-numpy python3-dev)")
endif()
if(NOT FLIPSIM_CORE_ONLY)
  set_tests_properties(python.module PROPERTIES LABELS python TIMEOUT 600)
endif()

# Real clients read what a run writes (label "clients"): python3-openvdb, Blender and ParaView.
# One small run is their fixture; a client that is not installed skips (scripts/setup.sh test
# installs them).
set(CLIENTS_OUT ${CMAKE_CURRENT_BINARY_DIR}/clients_out)
add_test(NAME clients.run
         COMMAND $<TARGET_FILE:flipsim_cli> run ${CMAKE_CURRENT_SOURCE_DIR}/clients/scene.json --out ${CLIENTS_OUT} -q)
set_tests_properties(clients.run PROPERTIES FIXTURES_SETUP clients_out LABELS clients)
find_program(SYSTEM_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)  # Debian's, which has pyopenvdb
find_program(BLENDER blender)
find_program(PVPYTHON pvpython)
# A client that is missing makes its test fail with this message rather than vanish.
foreach(tool SYSTEM_PYTHON3 BLENDER PVPYTHON)
  if(NOT ${tool})
    set(${tool} ${CMAKE_CURRENT_SOURCE_DIR}/clients/missing.sh ${tool})
  endif()
endforeach()
add_test(NAME clients.python_openvdb
         COMMAND ${CMAKE_COMMAND} -E env PYTHONDONTWRITEBYTECODE=1
                 ${SYSTEM_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/clients/vdb_check.py ${CLIENTS_OUT})
add_test(NAME clients.blender
         COMMAND ${BLENDER} -b --factory-startup --python-exit-code 1
                 --python ${CMAKE_CURRENT_SOURCE_DIR}/clients/blender_check.py -- ${CLIENTS_OUT})
add_test(NAME clients.ffprobe
         COMMAND ${CMAKE_COMMAND} -E env PYTHONDONTWRITEBYTECODE=1
                 ${SYSTEM_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/clients/movie_check.py ${CLIENTS_OUT})
add_test(NAME clients.paraview
         COMMAND ${PVPYTHON} --force-offscreen-rendering ${CMAKE_CURRENT_SOURCE_DIR}/clients/paraview_check.py ${CLIENTS_OUT})
set_tests_properties(clients.python_openvdb clients.ffprobe clients.blender clients.paraview PROPERTIES
                     FIXTURES_REQUIRED clients_out LABELS clients TIMEOUT 300
                     ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1")
# The Blender add-on (blender/flipsim_blender): enabled headless, it bakes a small dam break with
# this build's flipsim, loads the surface and renders a frame with Cycles.
add_test(NAME clients.blender_addon
         COMMAND ${CMAKE_COMMAND} -E env FLIPSIM=$<TARGET_FILE:flipsim_cli>
                 FLIPSIM_RENDER_OUT=${CMAKE_CURRENT_BINARY_DIR}/blender_addon_test.png PYTHONDONTWRITEBYTECODE=1
                 ${BLENDER} -b --factory-startup --python-exit-code 1
                 --python ${CMAKE_CURRENT_SOURCE_DIR}/clients/blender_addon_test.py)
set_tests_properties(clients.blender_addon PROPERTIES LABELS clients TIMEOUT 300)

# The validation suite (docs/validation.md): each case a ctest of its own, label "validation";
# scripts/validation_report.sh runs them all and writes the report.
add_executable(flipsim_validation validation/validation.cpp)
target_link_libraries(flipsim_validation PRIVATE flipsim flipsim_io nlohmann_json::nlohmann_json flipsim_warnings)
target_compile_definitions(flipsim_validation PRIVATE FLIPSIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
foreach(case hydrostatic sloshing rotating_sphere poisson column_collapse dam_break_volume source_flux color_diffusion
             viscous_sloshing taylor_green viscous_slump laplace_pressure rayleigh_oscillation
             floating_bodies body_momentum friction_slope deforming_level viscous_body narrow_band)
  add_test(NAME validation.${case} COMMAND flipsim_validation --out ${CMAKE_BINARY_DIR}/validation ${case})
  set_tests_properties(validation.${case} PROPERTIES LABELS validation TIMEOUT 900)
endforeach()
# The report generator reads what the cases wrote (into the build tree, not docs/).
set_tests_properties(validation.hydrostatic validation.sloshing validation.rotating_sphere validation.poisson
                     validation.column_collapse validation.dam_break_volume validation.source_flux validation.color_diffusion
                     validation.viscous_sloshing validation.taylor_green validation.viscous_slump
                     validation.laplace_pressure validation.rayleigh_oscillation
                     validation.floating_bodies validation.body_momentum validation.friction_slope validation.deforming_level
                     validation.viscous_body validation.narrow_band PROPERTIES FIXTURES_SETUP validation_results)
add_test(NAME validation.report
         COMMAND ${SYSTEM_PYTHON3} ${PROJECT_SOURCE_DIR}/scripts/validation_report.py
                 ${CMAKE_BINARY_DIR}/validation ${CMAKE_BINARY_DIR}/validation_report/validation.md)
set_tests_properties(validation.report PROPERTIES FIXTURES_REQUIRED validation_results LABELS validation)

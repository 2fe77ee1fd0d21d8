add_library(flipsim_app
  run_command.cpp
  bench_command.cpp
  mesh_command.cpp
  whitewater_command.cpp
  render_command.cpp
  plot_command.cpp
  figure_command.cpp
  sweep_command.cpp
  python_script.cpp
)
target_include_directories(flipsim_app PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
# `flipsim plot` runs this Python script, built into the binary so it works from anywhere.
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/plot_stats.py FLIPSIM_PLOT_SCRIPT)
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/plot_sweep.py FLIPSIM_SWEEP_PLOT_SCRIPT)
configure_file(plot_script.h.in ${CMAKE_CURRENT_BINARY_DIR}/generated/cli/plot_script.h @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS plot_stats.py plot_sweep.py)
target_include_directories(flipsim_app PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
# The figure command's default scene (scenes/bunny_drop_64.json) when --scene is not given.
target_compile_definitions(flipsim_app PRIVATE FLIPSIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(flipsim_app PUBLIC flipsim flipsim_io flipsim_surface flipsim_whitewater flipsim_render flipsim_runner PRIVATE flipsim_warnings)

add_executable(flipsim_cli main.cpp)
set_target_properties(flipsim_cli PROPERTIES OUTPUT_NAME flipsim RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
target_link_libraries(flipsim_cli PRIVATE flipsim_app CLI11::CLI11 flipsim_warnings)

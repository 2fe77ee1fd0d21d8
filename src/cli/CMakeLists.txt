add_library(flipsim_app
  run_command.cpp
  bench_command.cpp
  progress.cpp
  mesh_command.cpp
)
target_include_directories(flipsim_app PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(flipsim_app PUBLIC flipsim flipsim_io flipsim_surface PRIVATE flipsim_warnings)

add_executable(flipsim_cli main.cpp)
set_target_properties(flipsim_cli PROPERTIES OUTPUT_NAME flipsim RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
target_link_libraries(flipsim_cli PRIVATE flipsim_app CLI11::CLI11 flipsim_warnings)

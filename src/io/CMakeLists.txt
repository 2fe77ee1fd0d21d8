# File formats and scene parsing live here, outside the solver core.
add_library(flipsim_io
  scene_json.cpp
  mesh_io.cpp
  input_file.cpp
  ply.cpp
  output.cpp
  process.cpp
  checkpoint.cpp
  vtk.cpp
)
target_include_directories(flipsim_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(flipsim_io PUBLIC flipsim PRIVATE nlohmann_json::nlohmann_json flipsim_warnings)
target_compile_definitions(flipsim_io PRIVATE JSON_DIAGNOSTICS=1)
if(FLIPSIM_FUZZ)
  # Coverage for libFuzzer where the readers are; the solver core stays uninstrumented so the
  # sanitizer build's test suite runs at its speed.
  target_compile_options(flipsim_io PRIVATE -fsanitize=fuzzer-no-link)
endif()

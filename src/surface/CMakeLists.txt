# Surface meshes and OpenVDB volumes for output: the only place OpenVDB is used (its headers
# cost seconds per TU and stay in surface.cpp). Deps: the core, src/io, OpenVDB.
list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB)
find_package(OpenVDB REQUIRED)
add_library(flipsim_surface STATIC
  surface.cpp
  sheets.cpp
  mesh_file.cpp
  mesh_normals.cpp
  frame_outputs.cpp
  particle_vdb.cpp
)
target_include_directories(flipsim_surface PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(flipsim_surface PUBLIC flipsim flipsim_io PRIVATE OpenVDB::openvdb flipsim_warnings)
if(FLIPSIM_FUZZ)
  # Coverage for libFuzzer on the surface-mesh readers (fuzz/fuzz_surface.cpp) only; the
  # rest of this library (OpenVDB) stays uninstrumented.
  set_source_files_properties(mesh_file.cpp PROPERTIES COMPILE_OPTIONS -fsanitize=fuzzer-no-link)
endif()

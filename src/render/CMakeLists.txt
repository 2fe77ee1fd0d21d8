# Preview images, figures and movies: the presentation side (docs/architecture.md §4). Embree 3 traces the
# rays, stb writes and reads the PNGs (zlib deflates them). Deps: the core, src/io, src/surface
# (its mesh type).
find_package(embree 3 REQUIRED)
find_package(ZLIB REQUIRED)
find_path(STB_INCLUDE_DIR stb_image_write.h PATH_SUFFIXES stb REQUIRED)
add_library(flipsim_render STATIC
  camera.cpp
  preview.cpp
  image.cpp
  preview_outputs.cpp
  figure.cpp
  stb_impl.cpp
)
target_include_directories(flipsim_render PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_include_directories(flipsim_render SYSTEM PRIVATE ${STB_INCLUDE_DIR})
target_link_libraries(flipsim_render PUBLIC flipsim flipsim_io flipsim_surface PRIVATE embree ZLIB::ZLIB TBB::tbb flipsim_warnings)
# stb's own code is not held to this project's warnings.
set_source_files_properties(stb_impl.cpp PROPERTIES COMPILE_OPTIONS "-w")

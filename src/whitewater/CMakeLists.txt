# Whitewater (spray, foam, bubbles) made from what a run wrote each frame: the stepping
# (whitewater.cpp, plain C++) and its files and fields (whitewater_files.cpp, through
# src/surface's VDB readers). Deps: the core, src/io, src/surface.
add_library(flipsim_whitewater STATIC
  whitewater.cpp
  whitewater_files.cpp
)
target_include_directories(flipsim_whitewater PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(flipsim_whitewater PUBLIC flipsim flipsim_io flipsim_surface PRIVATE flipsim_warnings)

# The run loop as a library (flipsim/run.h): scenes read by name, and flipsim::run with its
# outputs, background writer, checkpoints, resume, guards and stop handling. The CLI, the
# Python module and other programs drive flipsim through it. Deps: the core, src/io,
# src/surface, src/render.
add_library(flipsim_runner
  api.cpp
  run.cpp
  output_queue.cpp
  progress.cpp
  run_folder.cpp
)
# flipsim/run.h and flipsim/flipsim.h (public), runner/*.h (the CLI's too).
target_include_directories(flipsim_runner PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(flipsim_runner PUBLIC flipsim PRIVATE flipsim_io flipsim_surface flipsim_render flipsim_warnings)

# One INTERFACE target carries the warning flags, so every flipsim target gets the same set.
add_library(flipsim_warnings INTERFACE)
target_compile_options(flipsim_warnings INTERFACE -Wall -Wextra -Wshadow)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(flipsim_warnings INTERFACE -Wno-maybe-uninitialized)
endif()
if(FLIPSIM_WERROR)
  target_compile_options(flipsim_warnings INTERFACE -Werror)
endif()

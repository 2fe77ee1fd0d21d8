# One INTERFACE target carries the warning flags, so every flipsim target gets the same set.
add_library(flipsim_warnings INTERFACE)
target_compile_options(flipsim_warnings INTERFACE -Wall -Wextra -Wshadow -Wno-maybe-uninitialized)
if(FLIPSIM_WERROR)
  target_compile_options(flipsim_warnings INTERFACE -Werror)
endif()

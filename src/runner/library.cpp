// The installed library's own symbol (flipsim/run.h): the rest of libflipsim.so is the core,
// io, surface, render and runner archives taken whole.
#include "flipsim/run.h"

#ifndef FLIPSIM_VERSION
#define FLIPSIM_VERSION "unknown"
#endif

namespace flipsim {
const char* version() { return FLIPSIM_VERSION; }
}  // namespace flipsim

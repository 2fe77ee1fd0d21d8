#include "flipsim/core/heap.h"

#include <cstdlib>
#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace flipsim {

namespace {
bool g_one_arena = false;
}  // namespace

bool use_one_heap_arena() {
#if defined(__GLIBC__)
    if (std::getenv("MALLOC_ARENA_MAX")) return false;  // the user's choice stands
    g_one_arena = mallopt(M_ARENA_MAX, 1) == 1;
#endif
    return g_one_arena;
}

bool one_heap_arena() { return g_one_arena; }

}  // namespace flipsim

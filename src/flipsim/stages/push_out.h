/// @file stages/push_out.h
/// Keeps particles out of solids (DESIGN.md §1 step 11). The domain walls are planes: a
/// particle that ended closer than `margin` to a wall (or beyond it) is moved back along the
/// wall normal, and its velocity component into the wall is removed.
#pragma once
#include "flipsim/grid/grid_spec.h"
#include "flipsim/particles/particles.h"

namespace flipsim {

struct PushOutStats {
    size_t pushed = 0;  ///< particles moved this substep
};

PushOutStats push_out_of_solids(const GridSpec& g, double margin, Particles& p);

}  // namespace flipsim

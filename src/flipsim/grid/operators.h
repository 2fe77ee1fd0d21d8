/// @file grid/operators.h
/// Discrete operators on the MAC grid.
#pragma once
#include "flipsim/grid/mac_grid.h"

namespace flipsim {

/// Central divergence of cell (i,j,k) in 1/s: sum of face fluxes / dx (Bridson 2nd ed. eq. 4.9).
/// `weights`, when given, are face open fractions (1 = fully open, 0 = closed by a solid).
double divergence(const MacVelocity& vel, const GridSpec& g, int i, int j, int k,
                  const MacArrays<float>* weights = nullptr);

}  // namespace flipsim

/// @file grid/operators.h
/// Discrete operators on the MAC grid.
#pragma once
#include <cstdint>

#include "flipsim/grid/array3.h"
#include "flipsim/grid/mac_grid.h"

namespace flipsim {

/// Central divergence of cell (i,j,k) in 1/s: sum of face fluxes / dx (Bridson 2nd ed. eq. 4.9).
/// `weights`, when given, are face open fractions (1 = fully open, 0 = closed by a solid).
double divergence(const MacVelocity& vel, const GridSpec& g, int i, int j, int k,
                  const MacArrays<float>* weights = nullptr);

/// Chessboard dilation of a mask by r cells (out(c) = 1 where a nonzero cell of `in` lies
/// within r cells along every axis; cells outside the grid count as 0): three 1-D passes over
/// whole rows of bytes. `tmp` is scratch and may be `in` (then overwritten); `out` may not alias
/// either.
void dilate_chessboard(const Array3<uint8_t>& in, int r, Array3<uint8_t>& out, Array3<uint8_t>& tmp);

}  // namespace flipsim

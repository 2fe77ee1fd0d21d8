/// @file grid/mac_grid.h
/// Per-face data on the staggered grid (see grid_spec.h for the layout).
#pragma once
#include "flipsim/grid/array3.h"
#include "flipsim/grid/grid_spec.h"

namespace flipsim {

/// One array per velocity component; used for velocities, weights and face flags.
template <class T>
struct MacArrays {
    Array3<T> u, v, w;

    MacArrays() = default;
    explicit MacArrays(const GridSpec& g, T init = T{}) { resize(g, init); }
    void resize(const GridSpec& g, T init = T{}) {
        u.resize(g.face_size(0), init);
        v.resize(g.face_size(1), init);
        w.resize(g.face_size(2), init);
    }
    void fill(T x) { u.fill(x); v.fill(x); w.fill(x); }
    Array3<T>& operator[](int axis) { return axis == 0 ? u : (axis == 1 ? v : w); }
    const Array3<T>& operator[](int axis) const { return axis == 0 ? u : (axis == 1 ? v : w); }
};

using MacVelocity = MacArrays<float>;

}  // namespace flipsim

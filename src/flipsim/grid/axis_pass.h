/// @file grid/axis_pass.h
/// One pass of a separable 3-cell stencil along an axis of a cell array: out(c) =
/// combine(in(c), in(c - e_a) or null, in(c + e_a) or null), null where that neighbour is
/// outside the grid. Three passes (x, y, z) give a 3x3x3 smoothing, maximum or dilation at
/// the cost of three sweeps. Rows in parallel; each output depends on its inputs only, so the
/// result does not depend on the thread count.
#pragma once
#include "flipsim/core/parallel.h"
#include "flipsim/grid/array3.h"

namespace flipsim {

template <class T, class Combine>
void axis_pass(const Array3<T>& in, int a, Array3<T>& out, Combine&& combine) {
    const Index3 n = in.size();
    if (out.size() != n) out.resize(n);
    const size_t stride = a == 0 ? 1 : a == 1 ? size_t(n.x) : size_t(n.x) * size_t(n.y);
    // Plain pointers: a store of a byte type through out[c] may alias the arrays' own
    // pointers, which the loop would then reload per cell.
    const T* src = in.data();
    T* dst = out.data();
    parallel_rows(n.y, n.z, [&, src, dst](int j, int k) {
        const size_t base = flat_index(n, 0, j, k);
        const int idx[2] = {j, k};
        auto one = [&](int i) {
            const int pos = a == 0 ? i : idx[a - 1];
            const size_t c = base + size_t(i);
            dst[c] = combine(src[c], pos > 0 ? src + c - stride : nullptr, pos + 1 < n[a] ? src + c + stride : nullptr);
        };
        // The cells with both neighbours in a loop of their own, without the tests, which the
        // compiler vectorizes; the row's ends along x, and rows on a side along y or z, as above.
        const bool inner = a == 0 || (idx[a - 1] > 0 && idx[a - 1] + 1 < n[a]);
        if (!inner || n.x < 3) {
            for (int i = 0; i < n.x; ++i) one(i);
            return;
        }
        const int i0 = a == 0 ? 1 : 0, i1 = a == 0 ? n.x - 1 : n.x;
        if (a == 0) one(0);
        for (int i = i0; i < i1; ++i) {
            const size_t c = base + size_t(i);
            dst[c] = combine(src[c], src + c - stride, src + c + stride);
        }
        if (a == 0) one(n.x - 1);
    });
}

/// axis_pass along x, y and z in turn (axes of a single cell skipped); `tmp` is scratch.
template <class T, class Combine>
void axis_passes(Array3<T>& field, Array3<T>& tmp, Combine&& combine) {
    for (int a = 0; a < 3; ++a) {
        if (field.size()[a] <= 1) continue;
        axis_pass(field, a, tmp, combine);
        field.swap(tmp);
    }
}

}  // namespace flipsim

/// @file grid/cell_box.h
/// The smallest box of cells holding every cell whose value meets a test, grown by a margin and
/// clamped to the grid: where a stage that only matters near the liquid or its surface works.
#pragma once
#include <algorithm>

#include "flipsim/core/parallel.h"
#include "flipsim/grid/array3.h"

namespace flipsim {

/// Cells [lo, hi) per axis; empty when no cell met the test.
struct CellBox {
    Index3 lo, hi;
    bool empty() const { return hi.x <= lo.x; }
};

/// The box of the cells of `a` with test(value) true, grown by `margin` cells on every side
/// (clamped to the grid). By rows in fixed chunks, so the same for any thread count.
template <class Test>
CellBox cell_box(const Array3<float>& a, Test&& test, int margin) {
    const Index3 n = a.size();
    struct Extent {
        int lo[3], hi[3];
    };
    const Extent none{{n.x, n.y, n.z}, {-1, -1, -1}};
    const Extent ext = parallel_reduce_chunks(
        size_t(n.y) * size_t(n.z), 8, none,
        [&](size_t b, size_t e) {
            Extent x = none;
            for (size_t row = b; row < e; ++row) {
                const int j = int(row % size_t(n.y)), k = int(row / size_t(n.y));
                const float* v = &a(0, j, k);
                for (int i = 0; i < n.x; ++i)
                    if (test(v[i])) {
                        const int c[3] = {i, j, k};
                        for (int d = 0; d < 3; ++d) {
                            x.lo[d] = std::min(x.lo[d], c[d]);
                            x.hi[d] = std::max(x.hi[d], c[d]);
                        }
                    }
            }
            return x;
        },
        [](Extent x, const Extent& y) {
            for (int d = 0; d < 3; ++d) {
                x.lo[d] = std::min(x.lo[d], y.lo[d]);
                x.hi[d] = std::max(x.hi[d], y.hi[d]);
            }
            return x;
        });
    CellBox box{{0, 0, 0}, {0, 0, 0}};
    if (ext.hi[0] < 0) return box;
    for (int d = 0; d < 3; ++d) {
        box.lo[d] = std::max(0, ext.lo[d] - margin);
        box.hi[d] = std::min(n[d], ext.hi[d] + margin + 1);
    }
    return box;
}

}  // namespace flipsim

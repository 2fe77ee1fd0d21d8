#include "flipsim/grid/operators.h"

#include <algorithm>

#include "flipsim/core/parallel.h"

namespace flipsim {

double divergence(const MacVelocity& vel, const GridSpec& g, int i, int j, int k,
                  const MacArrays<float>* wt) {
    auto w = [&](int axis, int a, int b, int c) -> double {
        return wt ? double((*wt)[axis](a, b, c)) : 1.0;
    };
    const double d = w(0, i + 1, j, k) * vel.u(i + 1, j, k) - w(0, i, j, k) * vel.u(i, j, k) +
                     w(1, i, j + 1, k) * vel.v(i, j + 1, k) - w(1, i, j, k) * vel.v(i, j, k) +
                     w(2, i, j, k + 1) * vel.w(i, j, k + 1) - w(2, i, j, k) * vel.w(i, j, k);
    return d / g.dx;
}

namespace {
/// One axis of the dilation: out(c) = OR of in over c ± r along `axis`.
void dilate_axis(const Array3<uint8_t>& in, int axis, int r, Array3<uint8_t>& out) {
    const Index3 n = in.size();
    out.resize(n);
    const size_t nx = size_t(n.x);
    parallel_rows(n.y, n.z, [&](int j, int k) {
        uint8_t* o = &out(0, j, k);
        if (axis == 0) {
            const uint8_t* row = &in(0, j, k);
            for (size_t i = 0; i < nx; ++i) o[i] = row[i] != 0;
            for (int d = 1; d <= r; ++d) {
                const size_t s = size_t(d);
                for (size_t i = s; i < nx; ++i) o[i] |= row[i - s] != 0;
                for (size_t i = 0; i + s < nx; ++i) o[i] |= row[i + s] != 0;
            }
            return;
        }
        const int at = axis == 1 ? j : k;
        const int lo = std::max(at - r, 0), hi = std::min(at + r, n[axis] - 1);
        for (size_t i = 0; i < nx; ++i) o[i] = 0;
        for (int q = lo; q <= hi; ++q) {
            const uint8_t* row = axis == 1 ? &in(0, q, k) : &in(0, j, q);
            for (size_t i = 0; i < nx; ++i) o[i] |= row[i] != 0;
        }
    });
}
}  // namespace

void dilate_chessboard(const Array3<uint8_t>& in, int r, Array3<uint8_t>& out, Array3<uint8_t>& tmp) {
    dilate_axis(in, 0, r, out);
    dilate_axis(out, 1, r, tmp);
    dilate_axis(tmp, 2, r, out);
}

}  // namespace flipsim

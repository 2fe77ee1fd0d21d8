#include "flipsim/grid/operators.h"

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

}  // namespace flipsim

/// @file core/float_box.h
/// A box with double bounds tested on float coordinates in float arithmetic (so the test
/// vectorizes over particles), with the double comparison's result: for any float x,
/// x >= lo (in double) exactly when x >= at_least(lo), and x <= hi exactly when x <= at_most(hi).
/// NaN is inside no box.
#pragma once
#include <cmath>
#include <limits>

#include "flipsim/core/types.h"

namespace flipsim {

/// The smallest float not below v.
inline float float_at_least(double v) {
    const float f = float(v);
    return double(f) < v ? std::nextafter(f, std::numeric_limits<float>::infinity()) : f;
}
/// The largest float not above v.
inline float float_at_most(double v) {
    const float f = float(v);
    return double(f) > v ? std::nextafter(f, -std::numeric_limits<float>::infinity()) : f;
}

struct FloatBox {
    float lo[3], hi[3];
    FloatBox(const Vec3d& l, const Vec3d& h) {
        for (int a = 0; a < 3; ++a) {
            lo[a] = float_at_least(l[a]);
            hi[a] = float_at_most(h[a]);
        }
    }
    /// 1 if (x, y, z) lies in the closed box, else 0; branch-free.
    unsigned contains(float x, float y, float z) const {
        return unsigned(x >= lo[0]) & unsigned(x <= hi[0]) & unsigned(y >= lo[1]) & unsigned(y <= hi[1]) &
               unsigned(z >= lo[2]) & unsigned(z <= hi[2]);
    }
};

/// 1 if v is finite (not NaN, not ±Inf), else 0; branch-free.
inline unsigned finite_bit(float v) { return unsigned(std::fabs(v) <= std::numeric_limits<float>::max()); }

}  // namespace flipsim

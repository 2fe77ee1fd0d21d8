#include "flipsim/stages/push_out.h"

#include <algorithm>
#include <vector>

#include "flipsim/core/parallel.h"

namespace flipsim {

namespace {
constexpr int kEnd = SolidStep::kSamples;

/// Steps 1 and 2 for one particle; true if it moved.
bool keep_out_of_obstacles(const SolidStep& solids, double margin, double h, const Vec3d* from,
                           bool frozen, Vec3d& x, Vec3d& v) {
    bool moved = false;
    if (from) {
        Vec3d lo, hi;
        for (int a = 0; a < 3; ++a) { lo[a] = std::min((*from)[a], x[a]); hi[a] = std::max((*from)[a], x[a]); }
        if (!solids.may_touch(lo, hi, margin)) return false;
        Vec3d prev = *from;
        for (int s = 1; s <= kEnd; ++s) {
            const Vec3d q = *from + (x - *from) * (double(s) / kEnd);
            if (solids.phi(q, frozen ? kEnd : s) < 0.0) {
                x = frozen ? prev : solids.carry_to_end(prev, s - 1);
                moved = true;
                break;
            }
            prev = q;
        }
    } else if (!solids.may_touch(x, x, margin)) {
        return false;
    }
    for (int iter = 0; iter < 4; ++iter) {
        const double phi = solids.phi(x, kEnd);
        if (!(phi < margin)) break;
        const Vec3d n = solids.normal(x, h, kEnd);
        x += n * (margin - phi + (iter ? 0.1 * margin : 0.0));
        const Vec3d rel = v - solids.velocity(x);
        const double vn = dot(rel, n);
        if (vn < 0) v -= n * vn;
        moved = true;
    }
    return moved;
}
}  // namespace

PushOutStats push_out_of_solids(const GridSpec& g, double margin, Particles& p,
                                const DomainSides& sides, const SolidStep* solids,
                                const Particles* start, bool frozen) {
    const Vec3d lo = g.origin + Vec3d(margin, margin, margin);
    const Vec3d hi = g.max_corner() - Vec3d(margin, margin, margin);
    const Vec3d dlo = g.origin, dhi = g.max_corner();
    float* pos[3] = {p.x.data(), p.y.data(), p.z.data()};
    float* vel[3] = {p.vx.data(), p.vy.data(), p.vz.data()};
    const bool obstacles = solids && !solids->empty();
    const bool open = sides.any_open();
    std::vector<uint8_t> keep(open ? p.size() : 0, 1);
    const double h = 0.05 * g.dx;
    const double pushed = parallel_sum(p.size(), [&](size_t i) {
        bool moved = false;
        if (obstacles) {
            Vec3d x = p.position(i), v = p.velocity(i);
            const Vec3d from = start ? start->position(i) : Vec3d();
            if (keep_out_of_obstacles(*solids, margin, h, start ? &from : nullptr, frozen, x, v)) {
                for (int a = 0; a < 3; ++a) { pos[a][i] = float(x[a]); vel[a][i] = float(v[a]); }
                moved = true;
            }
        }
        for (int a = 0; a < 3; ++a) {
            const double x = pos[a][i];
            if (x != x) {  // NaN positions are put on the wall rather than lost
                pos[a][i] = float(lo[a]);
                vel[a][i] = 0;
                moved = true;
            } else if (x < lo[a]) {
                if (sides.open[a][0]) { if (x < dlo[a]) keep[i] = 0; continue; }
                pos[a][i] = float(lo[a]);
                if (vel[a][i] < 0 || vel[a][i] != vel[a][i]) vel[a][i] = 0;
                moved = true;
            } else if (x > hi[a]) {
                if (sides.open[a][1]) { if (x >= dhi[a]) keep[i] = 0; continue; }
                pos[a][i] = float(hi[a]);
                if (vel[a][i] > 0) vel[a][i] = 0;
                moved = true;
            }
        }
        return moved ? 1.0 : 0.0;
    }, 4096);
    PushOutStats st{size_t(pushed), 0};
    if (open) {
        const size_t before = p.size();
        if (std::find(keep.begin(), keep.end(), uint8_t(0)) != keep.end()) p.compact(keep);
        st.removed = before - p.size();
    }
    return st;
}

size_t count_inside_solids(const Particles& p, const SolidStep& solids) {
    if (solids.empty()) return 0;
    return size_t(parallel_sum(p.size(), [&](size_t i) {
        const Vec3d x = p.position(i);
        return solids.may_touch(x, x, 0.0) && solids.phi(x) < 0.0 ? 1.0 : 0.0;
    }, 4096));
}

}  // namespace flipsim

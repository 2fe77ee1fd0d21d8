#include "flipsim/stages/push_out.h"

#include <algorithm>
#include <vector>

#include "flipsim/core/float_box.h"
#include "flipsim/core/parallel.h"

namespace flipsim {

namespace {
constexpr int kEnd = SolidStep::kSamples;

/// Steps 1 and 2 for one particle; true if it moved.
/// Where an obstacle meets a domain wall (a box standing on the floor), the SDF inside it near
/// the wall points out through the wall, and the wall puts the particle straight back. Then
/// the particle leaves by the shortest axis path that stays inside the walls instead.
bool exit_along_axes(const SolidStep& solids, double margin, double dx, const Vec3d& lo, const Vec3d& hi,
                     Vec3d& x) {
    double best = 1e30;
    Vec3d best_x = x;
    for (int a = 0; a < 3; ++a)
        for (int sgn = -1; sgn <= 1; sgn += 2) {
            Vec3d e;
            e[a] = sgn;
            double inside = 0, outside = -1;
            for (double t = 0.25 * dx; t <= 3.0 * dx + 1e-12; t += 0.25 * dx) {
                const Vec3d q = x + e * t;
                if (q[a] < lo[a] || q[a] > hi[a]) break;
                if (solids.phi(q) > margin) { outside = t; break; }
                inside = t;
            }
            if (outside < 0 || outside >= best) continue;
            for (int it = 0; it < 6; ++it) {  // bisect to the surface, then step out by the margin
                const double mid = 0.5 * (inside + outside);
                (solids.phi(x + e * mid) > margin ? outside : inside) = mid;
            }
            best = outside;
            best_x = x + e * outside;
        }
    if (best >= 1e30) return false;
    x = best_x;
    return true;
}

bool keep_out_of_obstacles(const SolidStep& solids, double margin, double h, const Vec3d* from,
                           const Vec3d& wall_lo, const Vec3d& wall_hi, double dx, Vec3d& x, Vec3d& v) {
    bool moved = false;
    if (from) {
        Vec3d lo, hi;
        for (int a = 0; a < 3; ++a) { lo[a] = std::min((*from)[a], x[a]); hi[a] = std::max((*from)[a], x[a]); }
        if (!solids.may_touch(lo, hi, margin)) return false;
        Vec3d prev = *from;
        for (int s = 1; s <= kEnd; ++s) {
            const Vec3d q = *from + (x - *from) * (double(s) / kEnd);
            if (solids.phi(q, s) < 0.0) {
                x = solids.carry_to_end(prev, s - 1);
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
        const Vec3d target = x + n * (margin - phi + (iter ? 0.1 * margin : 0.0));
        bool in_walls = true;
        for (int a = 0; a < 3; ++a) in_walls = in_walls && target[a] >= wall_lo[a] && target[a] <= wall_hi[a];
        if (in_walls || !exit_along_axes(solids, margin, dx, wall_lo, wall_hi, x)) x = target;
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
                                const Particles* start, std::vector<Vec3d>* impulses) {
    const Vec3d lo = g.origin + Vec3d(margin, margin, margin);
    const Vec3d hi = g.max_corner() - Vec3d(margin, margin, margin);
    const Vec3d dlo = g.origin, dhi = g.max_corner();
    float* pos[3] = {p.x.data(), p.y.data(), p.z.data()};
    float* vel[3] = {p.vx.data(), p.vy.data(), p.vz.data()};
    const bool obstacles = solids && !solids->empty();
    const bool open = sides.any_open();
    std::vector<uint8_t> keep(open ? p.size() : 0, 1);
    const double h = 0.05 * g.dx;
    // The box the walls allow (open sides do not bound it).
    Vec3d wall_lo = lo, wall_hi = hi;
    for (int a = 0; a < 3; ++a) {
        if (sides.open[a][0]) wall_lo[a] = -1e30;
        if (sides.open[a][1]) wall_hi[a] = 1e30;
    }
    // Domain walls: back inside, velocity into the wall removed. Particles past an open side
    // are marked for removal.
    auto walls = [&](size_t i) {
        bool moved = false;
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
        return moved;
    };
    const FloatBox box(lo, hi);
    using Impulses = std::vector<Vec3d>;
    const size_t n_obstacles = obstacles ? solids->size() : 0;
    auto one = [&](size_t i, Impulses* J) {
        // Walls first: an obstacle standing on a wall must get the last word, or the wall
        // could put a particle from below the floor back up into the obstacle.
        bool moved = walls(i);
        if (obstacles) {
            Vec3d x = p.position(i), v = p.velocity(i);
            const Vec3d from = start ? start->position(i) : Vec3d();
            if (keep_out_of_obstacles(*solids, margin, h, start ? &from : nullptr, wall_lo, wall_hi,
                                      g.dx, x, v)) {
                if (J) {  // what the obstacle gave it, at the velocity it is stored with
                    const int o = solids->nearest_index(x);
                    if (o >= 0) {
                        (*J)[size_t(o)] += Vec3d(float(v.x), float(v.y), float(v.z)) - p.velocity(i);
                    }
                }
                for (int a = 0; a < 3; ++a) { pos[a][i] = float(x[a]); vel[a][i] = float(v[a]); }
                walls(i);  // only acts when no exit within the walls was found
                moved = true;
            }
        }
        return moved ? 1.0 : 0.0;
    };
    auto chunk = [&](size_t b, size_t e, Impulses* J) {
        if (!obstacles) {
            // Without obstacles only the walls act, and not on a particle inside [lo, hi]
            // (NaN is not): a chunk all inside is left as it is, tested in one pass that
            // vectorizes.
            const float *x = pos[0], *y = pos[1], *z = pos[2];
            unsigned inside = 1;
            for (size_t i = b; i < e; ++i) inside &= box.contains(x[i], y[i], z[i]);
            if (inside) return 0.0;
        }
        double sum = 0.0;
        for (size_t i = b; i < e; ++i) sum += one(i, J);
        return sum;
    };
    double pushed = 0.0;
    if (impulses) {
        // Per chunk, combined in chunk order: the same sums for any thread count.
        struct Partial {
            double pushed = 0.0;
            Impulses j;
        };
        Partial all = parallel_reduce_chunks(
            p.size(), 4096, Partial{0.0, Impulses(n_obstacles, Vec3d())},
            [&](size_t b, size_t e) {
                Partial c{0.0, Impulses(n_obstacles, Vec3d())};
                c.pushed = chunk(b, e, &c.j);
                return c;
            },
            [](Partial a, const Partial& b) {
                a.pushed += b.pushed;
                for (size_t o = 0; o < a.j.size(); ++o) a.j[o] += b.j[o];
                return a;
            });
        pushed = all.pushed;
        *impulses = std::move(all.j);
    } else {
        pushed = parallel_reduce_chunks(
            p.size(), 4096, 0.0, [&](size_t b, size_t e) { return chunk(b, e, nullptr); },
            [](double a, double b) { return a + b; });
    }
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

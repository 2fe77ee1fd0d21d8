#include "flipsim/stages/sources.h"

#include <algorithm>
#include <cmath>

#include "flipsim/core/parallel.h"
#include "flipsim/stages/labels.h"

namespace flipsim {

namespace {

/// World bounds of a shape placed by `at`, clipped to the domain (false when they miss it).
bool placed_bounds(const Shape& shape, const RigidTransform& at, bool moved, const GridSpec& g, Vec3d& lo, Vec3d& hi) {
    Vec3d rlo, rhi;
    shape.bounds(rlo, rhi);
    if (moved) {
        const double inf = std::numeric_limits<double>::infinity();
        lo = {inf, inf, inf};
        hi = {-inf, -inf, -inf};
        for (int c = 0; c < 8; ++c) {
            const Vec3d corner(c & 1 ? rhi.x : rlo.x, c & 2 ? rhi.y : rlo.y, c & 4 ? rhi.z : rlo.z);
            const Vec3d w = at.apply(corner);
            for (int a = 0; a < 3; ++a) {
                lo[a] = std::min(lo[a], w[a]);
                hi[a] = std::max(hi[a], w[a]);
            }
        }
    } else {
        lo = rlo;
        hi = rhi;
    }
    const Vec3d dlo = g.origin, dhi = g.max_corner();
    for (int a = 0; a < 3; ++a) {
        lo[a] = std::max(lo[a], dlo[a]);
        hi[a] = std::min(hi[a], dhi[a]);
        if (!(lo[a] < hi[a])) return false;
    }
    return true;
}

PlacedRegion place(const Shape& shape, const Motion& motion, const Vec3d& pivot, double t, uint32_t index) {
    PlacedRegion r;
    r.shape = shape;
    r.index = index;
    r.moved = motion.kind != MotionKind::Static;
    if (r.moved) r.at = motion.at(t, pivot);
    return r;
}

/// The cells a region's world bounds touch: [c0, c1) per axis.
void cell_box(const PlacedRegion& r, const GridSpec& g, Index3& c0, Index3& c1) {
    for (int a = 0; a < 3; ++a) {
        c0[a] = std::clamp(int(std::floor((r.lo[a] - g.origin[a]) / g.dx)), 0, g.n[a]);
        c1[a] = std::clamp(int(std::ceil((r.hi[a] - g.origin[a]) / g.dx)), 0, g.n[a]);
    }
}

/// A region's world bounds in float, for a pass over every particle that branches only where
/// one is near (it vectorizes; the exact test follows for those).
struct FloatBounds {
    float lo[3], hi[3];
    explicit FloatBounds(const PlacedRegion& r) {
        for (int a = 0; a < 3; ++a) {
            lo[a] = std::nextafter(float(r.lo[a]), -INFINITY);
            hi[a] = std::nextafter(float(r.hi[a]), INFINITY);
        }
    }
    bool near(float x, float y, float z) const {
        return x >= lo[0] && x <= hi[0] && y >= lo[1] && y <= hi[1] && z >= lo[2] && z <= hi[2];
    }
};
}  // namespace

bool PlacedRegion::contains(const Vec3d& p) const {
    if (p.x < lo.x || p.x > hi.x || p.y < lo.y || p.y > hi.y || p.z < lo.z || p.z > hi.z) return false;
    if (clip && dot(p, clip->up) > clip->level) return false;
    return shape.contains(moved ? at.inverse_apply(p) : p);
}

Vec3d PlacedRegion::velocity_at(const Vec3d& p) const {
    if (!add_motion || !(dt > 0)) return velocity;
    const Vec3d ref = at.inverse_apply(p);
    return velocity + (next.apply(ref) - at.apply(ref)) * (1.0 / dt);
}

std::vector<PlacedRegion> place_sources(const std::vector<Source>& sources, double t, double dt, const GridSpec& g) {
    std::vector<PlacedRegion> out;
    for (size_t i = 0; i < sources.size(); ++i) {
        const Source& s = sources[i];
        if (!s.active(t)) continue;
        PlacedRegion r = place(s.shape, s.motion, s.pivot, t, uint32_t(i));
        r.clip = s.clip;
        r.velocity = r.moved ? r.at.R * s.velocity : s.velocity;
        r.offset = s.velocity * (t - s.start);
        if (s.add_motion_velocity && r.moved && dt > 0) {
            r.add_motion = true;
            r.next = s.motion.at(t + dt, s.pivot);
            r.dt = dt;
        }
        if (placed_bounds(s.shape, r.at, r.moved, g, r.lo, r.hi)) out.push_back(r);
    }
    return out;
}

std::vector<PlacedRegion> place_sinks(const std::vector<Sink>& sinks, double t, const GridSpec& g) {
    std::vector<PlacedRegion> out;
    for (size_t i = 0; i < sinks.size(); ++i) {
        const Sink& s = sinks[i];
        if (!s.active(t)) continue;
        PlacedRegion r = place(s.shape, s.motion, s.pivot, t, uint32_t(i));
        if (placed_bounds(s.shape, r.at, r.moved, g, r.lo, r.hi)) out.push_back(r);
    }
    return out;
}

double source_dt_limit(const std::vector<PlacedRegion>& sources) {
    double limit = kForever;
    for (const PlacedRegion& r : sources) {
        // The velocity the liquid leaves with, at the region's centre (a moving source's own
        // motion included), and the region's extent along it.
        const Vec3d v = r.velocity_at((r.lo + r.hi) * 0.5);
        const double speed = length(v);
        if (!(speed > 0)) continue;
        double extent = 0;
        for (int a = 0; a < 3; ++a) extent += std::abs(v[a]) / speed * (r.hi[a] - r.lo[a]);
        limit = std::min(limit, extent / speed);
    }
    return limit;
}

EmitCounts emit_from_sources(const std::vector<PlacedRegion>& regions, const GridSpec& g, const SeedParams& prm,
                             const SolidStep* solids, Particles& p, std::vector<uint32_t>& from, EmitScratch& scratch) {
    from.clear();
    EmitCounts counts;
    counts.net.assign(regions.size(), 0);
    const int ppc = prm.particles_per_cell;
    const int strata = seed_strata(ppc);
    const int slots = strata > 0 ? 1 : ppc;          // particles a full sub-cell holds
    const double h = strata > 0 ? g.dx / strata : g.dx;  // sub-cell size
    const double jitter = prm.jitter * (1.0 - 1e-3);  // as seed_candidate, off the sub-cell faces
    for (size_t ri = 0; ri < regions.size(); ++ri) {
        const PlacedRegion& r = regions[ri];
        // The region's sub-cells move with its liquid: sub-cell U covers, in the source's own
        // frame, [U, U + 1)·h + offset. Those that can meet the shape:
        Vec3d rlo, rhi;
        r.shape.bounds(rlo, rhi);
        int64_t u0[3], nu[3];
        size_t total = 1;
        for (int a = 0; a < 3; ++a) {
            u0[a] = int64_t(std::floor((rlo[a] - r.offset[a]) / h));
            nu[a] = int64_t(std::floor((rhi[a] - r.offset[a]) / h)) - u0[a] + 1;
            total *= size_t(nu[a]);
        }
        if (total == 0 || total > (size_t(1) << 30)) continue;
        auto frame_of = [&](const Vec3d& x) { return (r.moved ? r.at.inverse_apply(x) : x) - r.offset; };
        // 1. The particles already in its bounds, each with its sub-cell and whether it is inside
        // the region (those inside take its velocity), listed per chunk in particle order.
        struct Seen {
            uint64_t sub;  // sub-cell, times 2, plus 1 if inside the region
            uint32_t particle;
        };
        const size_t np = p.size(), grain = 16384;
        std::vector<std::vector<Seen>> seen((np + grain - 1) / grain);
        const FloatBounds near(r);
        parallel_chunks(np, grain, [&](size_t b, size_t e) {
            std::vector<Seen>& list = seen[b / grain];
            for (size_t i = b; i < e; ++i) {
                if (!near.near(p.x[i], p.y[i], p.z[i])) continue;
                const Vec3d x = p.position(i);
                if (x.x < r.lo.x || x.x > r.hi.x || x.y < r.lo.y || x.y > r.hi.y || x.z < r.lo.z || x.z > r.hi.z) continue;
                const Vec3d u = frame_of(x);
                int64_t c[3];
                bool in_box = true;
                for (int a = 0; a < 3; ++a) {
                    c[a] = int64_t(std::floor(u[a] / h)) - u0[a];
                    in_box = in_box && c[a] >= 0 && c[a] < nu[a];
                }
                const bool inside = r.contains(x);
                if (in_box) list.push_back({uint64_t(c[0] + nu[0] * (c[1] + nu[1] * c[2])) * 2 + (inside ? 1 : 0), uint32_t(i)});
                if (inside) {
                    const Vec3d v = r.velocity_at(x);
                    p.vx[i] = float(v.x);
                    p.vy[i] = float(v.y);
                    p.vz[i] = float(v.z);
                    if (p.affine_enabled())
                        for (std::vector<float>& ch : p.affine) ch[i] = 0.0f;
                }
            }
        });
        // 2. A sub-cell inside the region keeps as many particles as the seeding puts there:
        // the first ones in particle order stay, later ones inside the region go (liquid that
        // splashed into a source does not crowd it).
        scratch.occupied.assign(total, 0);
        std::vector<uint8_t> keep;
        size_t thinned = 0;
        for (const auto& list : seen)
            for (const Seen& e : list) {
                uint8_t& o = scratch.occupied[e.sub / 2];
                if (o >= slots && (e.sub & 1)) {
                    if (keep.empty()) keep.assign(np, 1);
                    keep[e.particle] = 0;
                    ++thinned;
                    continue;
                }
                o = uint8_t(std::min(255, o + 1));
            }
        if (thinned > 0) {
            // Earlier regions' new particles (the last from.size() ones) may be among those
            // thinned: they are taken back from their region's count, and their list follows.
            const size_t first_new = np - from.size();
            size_t o = 0;
            for (size_t k = 0; k < from.size(); ++k) {
                if (keep[first_new + k]) {
                    from[o++] = from[k];
                } else {
                    counts.net[from[k]] -= 1;
                    --thinned;
                }
            }
            from.resize(o);
            p.compact(keep);
        }
        counts.net[ri] -= int64_t(thinned);
        // 3. Each empty sub-cell (or missing particle of a cell, without strata) inside the
        // region gets one at its own jittered point, hashed from the sub-cell's index in the
        // liquid's frame: the points move with the liquid, so the liquid leaving the source is
        // spaced as it was seeded and the flux is its velocity times its outflow area (points
        // drawn afresh in fixed sub-cells each substep crowd the source: 14 % too much flux).
        // Rows of sub-cells in parallel, per-row buffers in row order.
        std::vector<Particles> rows(size_t(nu[1]) * size_t(nu[2]));
        for (Particles& row : rows) {
            row.set_affine(p.affine_enabled());
            row.set_attributes(p.attributes());
        }
        parallel_rows(int(nu[1]), int(nu[2]), [&](int bj, int bk) {
            Particles& row = rows[size_t(bj) + size_t(nu[1]) * size_t(bk)];
            for (int64_t bi = 0; bi < nu[0]; ++bi) {
                const size_t cell = size_t(bi + nu[0] * (bj + nu[1] * int64_t(bk)));
                const int have = scratch.occupied[cell];
                if (have >= slots) continue;
                const int64_t U[3] = {u0[0] + bi, u0[1] + bj, u0[2] + bk};
                const uint64_t key = hash_mix(uint64_t(U[0])) ^ hash_mix(uint64_t(U[1]) * 0x632be59bd9b4e019ull) ^
                                     hash_mix(uint64_t(U[2]) * 0x8cb92ba72f3d8dd7ull);
                for (int q = have; q < slots; ++q) {
                    Vec3d u;
                    for (int a = 0; a < 3; ++a)
                        u[a] = (double(U[a]) + 0.5 + (hash_uniform(prm.seed, key, uint64_t(q) * 3 + uint64_t(a)) - 0.5) * jitter) * h;
                    const Vec3d y = u + r.offset;
                    const Vec3d x = r.moved ? r.at.apply(y) : y;
                    if (!r.contains(x)) continue;
                    if (solids && solids->may_touch(x, x, 0.0) && !(solids->phi(x, 0) > 0.0)) continue;
                    row.push_back(x, r.velocity_at(x));
                }
            }
        });
        size_t n = 0;
        for (const Particles& row : rows) n += row.size();
        if (n == 0) continue;
        for (const Particles& row : rows) p.append(row);
        from.resize(from.size() + n, uint32_t(ri));
        counts.net[ri] += int64_t(n);
    }
    return counts;
}

void impose_source_velocity(const std::vector<PlacedRegion>& sources, const GridSpec& g, const MacArrays<float>& weights,
                            MacVelocity& vel, FaceFlags& valid) {
    for (const PlacedRegion& r : sources) {
        Index3 c0, c1;
        cell_box(r, g, c0, c1);
        for (int a = 0; a < 3; ++a) {
            const Index3 fs = g.face_size(a);
            Index3 f0 = c0, f1 = c1;
            f1[a] = std::min(f1[a] + 1, fs[a]);  // the faces on the box's far side too
            parallel_rows(f1.y - f0.y, f1.z - f0.z, [&](int jj, int kk) {
                const int j = f0.y + jj, k = f0.z + kk;
                for (int i = f0.x; i < f1.x; ++i) {
                    if (!(weights[a](i, j, k) > 0.0f)) continue;
                    const Vec3d x = g.face_center(a, i, j, k);
                    if (!r.contains(x)) continue;
                    vel[a](i, j, k) = float(r.velocity_at(x)[a]);
                    valid[a](i, j, k) = 1;
                }
            });
        }
    }
}

void find_in_sources(const std::vector<PlacedRegion>& sources, const ParticleBins& bins, const GridSpec& g, const Particles& p,
                     InSources& out) {
    out.index.clear();
    out.x0.clear();
    out.v.clear();
    for (size_t ri = 0; ri < sources.size(); ++ri) {
        const PlacedRegion& r = sources[ri];
        Index3 c0, c1;
        cell_box(r, g, c0, c1);
        const int ny = c1.y - c0.y, nz = c1.z - c0.z;
        if (c1.x <= c0.x || ny <= 0 || nz <= 0) continue;
        // Rows of the box in parallel, each its own list, joined in row order.
        std::vector<InSources> rows(size_t(ny) * size_t(nz));
        parallel_rows(ny, nz, [&](int jj, int kk) {
            InSources& row = rows[size_t(jj) + size_t(ny) * size_t(kk)];
            for (int i = c0.x; i < c1.x; ++i) {
                const size_t c = g.cell_index(i, c0.y + jj, c0.z + kk);
                for (uint32_t q = bins.begin(c); q < bins.end(c); ++q) {
                    const Vec3d x = p.position(q);
                    if (!r.contains(x)) continue;
                    bool earlier = false;  // inside an earlier source: that one moves it
                    for (size_t e = 0; e < ri && !earlier; ++e) earlier = sources[e].contains(x);
                    if (earlier) continue;
                    row.index.push_back(q);
                    row.x0.push_back(x);
                    row.v.push_back(r.velocity_at(x));
                }
            }
        });
        for (const InSources& row : rows) {
            out.index.insert(out.index.end(), row.index.begin(), row.index.end());
            out.x0.insert(out.x0.end(), row.x0.begin(), row.x0.end());
            out.v.insert(out.v.end(), row.v.begin(), row.v.end());
        }
    }
}

void move_with_sources(const InSources& in, double dt, Particles& p) {
    parallel_for_each(in.index.size(), [&](size_t k) {
        const uint32_t i = in.index[k];
        const Vec3d x = in.x0[k] + in.v[k] * dt;
        p.x[i] = float(x.x);
        p.y[i] = float(x.y);
        p.z[i] = float(x.z);
        p.vx[i] = float(in.v[k].x);
        p.vy[i] = float(in.v[k].y);
        p.vz[i] = float(in.v[k].z);
    }, 4096);
}

size_t drain_sinks(const std::vector<PlacedRegion>& sinks, Particles& p) {
    if (sinks.empty() || p.empty()) return 0;
    std::vector<FloatBounds> bounds;
    for (const PlacedRegion& s : sinks) bounds.emplace_back(s);
    // Each chunk lists the particles it drains; most chunks list none.
    const size_t grain = 16384;
    std::vector<std::vector<uint32_t>> gone((p.size() + grain - 1) / grain);
    parallel_chunks(p.size(), grain, [&](size_t b, size_t e) {
        for (size_t i = b; i < e; ++i)
            for (size_t k = 0; k < sinks.size(); ++k)
                if (bounds[k].near(p.x[i], p.y[i], p.z[i]) && sinks[k].contains(p.position(i))) {
                    gone[b / grain].push_back(uint32_t(i));
                    break;
                }
    });
    size_t removed = 0;
    for (const auto& g : gone) removed += g.size();
    if (removed == 0) return 0;
    std::vector<uint8_t> keep(p.size(), 1);
    for (const auto& g : gone)
        for (uint32_t i : g) keep[i] = 0;
    p.compact(keep);
    return removed;
}

void open_sinks(const std::vector<PlacedRegion>& sinks, const GridSpec& g, std::initializer_list<Array3<float>*> phis,
                Array3<uint8_t>& pressure) {
    for (const PlacedRegion& s : sinks) {
        Index3 c0, c1;
        cell_box(s, g, c0, c1);
        parallel_rows(c1.y - c0.y, c1.z - c0.z, [&](int jj, int kk) {
            const int j = c0.y + jj, k = c0.z + kk;
            for (int i = c0.x; i < c1.x; ++i) {
                const Vec3d x = g.cell_center(i, j, k);
                if (!s.contains(x)) continue;
                const float inside = float(std::max(0.0, -s.sdf(x)));
                for (Array3<float>* phi : phis)
                    if (phi && phi->size() == g.n) (*phi)(i, j, k) = std::max((*phi)(i, j, k), inside);
                if (pressure(i, j, k) != kSolid) pressure(i, j, k) = kAir;
            }
        });
    }
}

}  // namespace flipsim

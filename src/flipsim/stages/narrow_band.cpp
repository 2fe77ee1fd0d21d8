#include "flipsim/stages/narrow_band.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "flipsim/core/parallel.h"
#include "flipsim/grid/operators.h"
#include "flipsim/grid/sample.h"
#include "flipsim/particles/seeding.h"
#include "flipsim/simd/simd.h"
#include "flipsim/stages/labels.h"
#include "flipsim/stages/reseed.h"
#if FLIPSIM_HAVE_HWY
#include "flipsim/simd/particle_kernels.h"
#endif

namespace flipsim {


void band_cells(const Array3<float>& surface, const GridSpec& g, double width, const Array3<float>* solid_phi,
                const std::vector<BandKeep>& keep, Array3<uint8_t>& band, Array3<uint8_t>& tmp, Array3<uint8_t>& near) {
    const Index3 n = g.n;
    const bool had = band.size() == n;  // the last call's deep cells become kBandWasDeep
    if (!had) band.resize(n);
    near.resize(n);
    const float liquid = float(-kGridLiquidDepth * g.dx), near_solid = float(2.0 * g.dx);
    // 1. The cells whose particles the band starts from: those not grid liquid, and those
    //    near an obstacle.
    parallel_for_each(g.cell_count(), [&](size_t c) {
        const bool solid = solid_phi && (*solid_phi)[c] < 0.0f;
        const bool grid = surface[c] <= liquid && !solid;
        near[c] = !grid || (solid_phi && (*solid_phi)[c] < near_solid);
    }, 16384);
    for (const BandKeep& b : keep) {
        const Index3 lo = g.cell_of(b.lo), hi = g.cell_of(b.hi);
        for (int k = lo.z; k <= hi.z; ++k)
            for (int j = lo.y; j <= hi.y; ++j)
                for (int i = lo.x; i <= hi.x; ++i) near(i, j, k) = 1;
    }
    // 2. Dilated by width - 2 cells (chessboard: one axis after the other).
    const int r = std::max(1, int(std::lround(width - kGridLiquidDepth)));
    dilate_chessboard(near, r, tmp, near);
    // 3. The bits; then the grid liquid next to a deep cell (its faces' kernels reach into the
    //    deep cells, where no particle is).
    parallel_for_each(g.cell_count(), [&](size_t c) {
        const bool solid = solid_phi && (*solid_phi)[c] < 0.0f;
        const bool grid = surface[c] <= liquid && !solid;
        const bool was = had && (band[c] & kBandDeep);
        band[c] = uint8_t((grid ? kBandGridLiquid : 0) | (grid && !tmp[c] ? kBandDeep : 0) | (was ? kBandWasDeep : 0));
        near[c] = band[c] & kBandDeep;
    }, 16384);
    dilate_chessboard(near, 1, tmp, near);
    parallel_for_each(g.cell_count(), [&](size_t c) {
        if (tmp[c] && (band[c] & kBandGridLiquid)) band[c] |= kBandCarried;
    }, 16384);
}

void band_surface(const Array3<float>& surface, const Array3<float>& deep, const GridSpec& g, Array3<float>& out) {
    if (out.size() != g.n) out.resize(g.n);
    const float liquid = float(-kGridLiquidDepth * g.dx);
    parallel_for_each(g.cell_count(), [&](size_t c) { out[c] = surface[c] > liquid ? surface[c] : deep[c]; }, 16384);
}

int BandAttributes::channels() const {
    return ((mask & kAttrAge) ? 1 : 0) + ((mask & kAttrSource) ? 1 : 0) + ((mask & kAttrColor) ? 3 : 0);
}

namespace {
/// The attribute channels of particle q, in BandAttributes' order.
int particle_attributes(const Particles& p, uint32_t mask, size_t q, float* out) {
    int n = 0;
    if (mask & kAttrAge) out[n++] = p.age[q];
    if (mask & kAttrSource) out[n++] = float(p.source[q]);
    if (mask & kAttrColor)
        for (int c = 0; c < 3; ++c) out[n++] = p.color[c][q];
    return n;
}
void set_particle_attributes(Particles& p, uint32_t mask, size_t q, const float* in) {
    int n = 0;
    if (mask & kAttrAge) p.age[q] = in[n++];
    if (mask & kAttrSource) p.source[q] = uint32_t(in[n++]);
    if (mask & kAttrColor)
        for (int c = 0; c < 3; ++c) p.color[c][q] = in[n++];
}
}  // namespace

BandStats maintain_band(const GridSpec& g, const Array3<uint8_t>& band, const ParticleBins& bins, const MacVelocity& vel,
                        int ppc, int min_particles, uint64_t key, Particles& p, BandScratch& s, const Array3<float>* open,
                        BandAttributes* attr) {
    if (attr && (attr->mask == 0 || int(attr->field.size()) != attr->channels())) attr = nullptr;
    BandStats st;
    const size_t cells = g.cell_count();
    // Per cell: how many to add (the cells that need some, in cell order); removal is every
    // particle of a deep cell.
    gather_cells<1>(g.n, [&](int, int, int, size_t c, std::array<std::vector<CellCount>, 1>& lists) {
        const uint8_t b = band[c];
        if (!(b & kBandGridLiquid) || (b & kBandDeep)) return;
        if (open && (*open)[c] < 1.0f) return;
        const uint32_t count = bins.count(c);
        // Where the band moved into the grid's liquid, as densely as seeded; elsewhere (a hole the
        // flow opened in the band) to the minimum, as density control fills the interior.
        const uint32_t target = (b & kBandWasDeep) ? uint32_t(ppc) : uint32_t(min_particles);
        if (count < uint32_t(min_particles) && target > count) lists[0].push_back({uint32_t(c), target - count});
    }, {&s.add});
    s.keep.assign(p.size(), 1);
    for (size_t c = 0; c < cells; ++c)
        if ((band[c] & kBandDeep) && bins.count(c) > 0) {
            for (uint32_t q = bins.begin(c); q < bins.end(c); ++q) {
                s.keep[q] = 0;
                ++st.removed;
            }
            if (!attr) continue;
            // The cell's field takes its first particle's: values are not blended, so two
            // coloured liquids stay two colours and a source a whole number.
            float one[5];
            const int nch = particle_attributes(p, attr->mask, bins.begin(c), one);
            for (int ch = 0; ch < nch; ++ch) attr->field[size_t(ch)][c] = one[ch];
        }
    const size_t added = new_particle_offsets(s.add, s.add_offset);
    if (!added && !st.removed) return st;
    // A new particle carries on the liquid around it: the attributes of the first kept particle
    // in its cell or its 3x3x3 neighbourhood (the band above it), as density control does.
    const bool inherit = p.attributes() != 0;
    if (inherit && added) {
        find_donors(g, bins, s.add, s.keep, s.donor);
        if (st.removed) remap_donors(s.keep, s.kept_before, s.donor);  // after the compaction
    }
    if (st.removed) p.compact(s.keep);
    if (added) {
        const size_t base = p.size();
        p.resize(base + added);
        parallel_for_each(s.add.size(), [&](size_t e) {
            const size_t c = s.add[e].cell;
            for (uint32_t q = 0; q < s.add[e].count; ++q) {
                const size_t o = base + s.add_offset[e] + q;
                place_new_particle(g, vel, key, c, 0, q, o, p);
                if (attr && attr->field[0][c] == attr->field[0][c]) {  // the grid carried its attributes (not NaN)
                    float in[5];
                    for (int ch = 0; ch < attr->channels(); ++ch) in[ch] = attr->field[size_t(ch)][c];
                    set_particle_attributes(p, attr->mask, o, in);
                } else if (inherit && s.donor[e] != UINT32_MAX) {
                    p.inherit(o, s.donor[e]);
                }
            }
        }, 16);
    }
    st.seeded = added;
    return st;
}

void carry_band_attributes(BandAttributes& attr, const MacVelocity& vel, double dt, const Array3<uint8_t>& band,
                           const GridSpec& g, Array3<float>& tmp) {
    const float nan = std::numeric_limits<float>::quiet_NaN();
    const bool aged = attr.mask & kAttrAge;
    for (size_t ch = 0; ch < attr.field.size(); ++ch) {
        Array3<float>& f = attr.field[ch];
        if (f.size() != g.n) f.resize(g.n, nan);
        tmp.resize(g.n);
        parallel_rows(g.n.y, g.n.z, [&](int j, int k) {
            for (int i = 0; i < g.n.x; ++i) {
                const size_t c = g.cell_index(i, j, k);
                if (!(band[c] & (kBandGridLiquid | kBandWasDeep))) {
                    tmp[c] = nan;
                    continue;
                }
                // The cell-centre velocity is the mean of the cell's faces along each axis.
                const Vec3d uc(0.5 * (double(vel.u(i, j, k)) + vel.u(i + 1, j, k)), 0.5 * (double(vel.v(i, j, k)) + vel.v(i, j + 1, k)),
                               0.5 * (double(vel.w(i, j, k)) + vel.w(i, j, k + 1)));
                const Vec3d x = g.cell_center(i, j, k);
                const Vec3d from = x - sample_velocity(vel, g, x - uc * (0.5 * dt)) * dt;
                const Index3 q = g.cell_of(from);
                const float v = f(q.x, q.y, q.z);
                tmp[c] = ch == 0 && aged && v == v ? v + float(dt) : v;
            }
        });
        f.swap(tmp);
    }
}

void label_grid_liquid(const Array3<uint8_t>& band, Array3<uint8_t>& labels) {
    parallel_for_each(labels.count(), [&](size_t c) {
        if ((band[c] & kBandGridLiquid) && labels[c] != kSolid) labels[c] = kFluid;
    }, 16384);
}

namespace {
/// The two cells' rows of bytes on either side of the faces of row (j, k) of `axis`: face i lies
/// between lo[i - shift] and hi[i], for i in [i0, i1). Null when the row is a domain side.
struct FaceRowCells {
    const uint8_t *lo = nullptr, *hi = nullptr;
    int shift = 0, i0 = 0, i1 = 0;
};
FaceRowCells face_row_cells(const Array3<uint8_t>& band, const GridSpec& g, int axis, int j, int k) {
    if (axis == 0) {
        const uint8_t* row = &band(0, j, k);
        return {row, row, 1, 1, g.n.x};  // face i: cells i - 1 and i, not the sides
    }
    const int at = axis == 1 ? j : k;
    if (at == 0 || at == g.n[axis]) return {};
    const uint8_t* lo = axis == 1 ? &band(0, j - 1, k) : &band(0, j, k - 1);
    return {lo, &band(0, j, k), 0, 0, g.n.x};
}

/// Calls f(i, j, k, face index, replace) for every interior face of `axis` between two grid-liquid
/// cells; `replace`: one of them is deep or next to one (kBandCarried), so the grid's velocity
/// replaces P2G's there (elsewhere it only fills a face P2G found no particle for).
template <class F>
void for_deep_faces(const Array3<uint8_t>& band, const GridSpec& g, int axis, F&& f) {
    const Index3 s = g.face_size(axis);
    parallel_rows(s.y, s.z, [&](int j, int k) {
        const FaceRowCells r = face_row_cells(band, g, axis, j, k);
        if (!r.hi) return;
        const size_t row = flat_index(s, 0, j, k);
        for (int i = r.i0; i < r.i1; ++i) {
            const uint8_t a = r.lo[i - r.shift], b = r.hi[i];
            if (a & b & kBandGridLiquid) f(i, j, k, row + size_t(i), bool((a | b) & kBandCarried));
        }
    });
}
}  // namespace

namespace {
/// The velocity at face (i, j, k) of `axis`, between two cells inside the grid: its own
/// component, and the others' four faces around it (what trilinear sampling gives there).
Vec3d face_velocity(const MacVelocity& vel, int axis, int i, int j, int k) {
    Vec3d u;
    u[axis] = vel[axis](i, j, k);
    for (const int b : {(axis + 1) % 3, (axis + 2) % 3}) {
        int lo[3] = {i, j, k};
        lo[axis] -= 1;  // the cell on the face's low side
        double sum = 0;
        for (int da = 0; da < 2; ++da)
            for (int db = 0; db < 2; ++db) {
                int q[3] = {lo[0], lo[1], lo[2]};
                q[axis] += da;
                q[b] += db;
                sum += vel[b](q[0], q[1], q[2]);
            }
        u[b] = 0.25 * sum;
    }
    return u;
}
}  // namespace

Vec3d carry_grid_velocity(const MacVelocity& vel, double dt, const Array3<uint8_t>& band, const GridSpec& g,
                          MacVelocity& carried) {
    if (carried.u.size() != g.face_size(0)) carried.resize(g);
    carried.fill(std::numeric_limits<float>::quiet_NaN());
#if FLIPSIM_HAVE_HWY
    if (simd_enabled()) {
        // A row's carried faces at once: the midpoint and the back-traced point sampled as G2P
        // samples (vectorized, float).
        simd::G2PArgs base;
        simd::set_velocity(base, vel, g, dt);
        for (int a = 0; a < 3; ++a) {
            const Index3 s = g.face_size(a);
            Array3<float>& out = carried[a];
            parallel_rows(s.y, s.z, [&](int j, int k) {
                thread_local std::vector<int> at;
                thread_local std::vector<float> buf;
                at.clear();
                const FaceRowCells r = face_row_cells(band, g, a, j, k);
                if (!r.hi) return;
                for (int i = r.i0; i < r.i1; ++i)
                    if (r.lo[i - r.shift] & r.hi[i] & kBandGridLiquid) at.push_back(i);
                if (at.empty()) return;
                const size_t m = at.size();
                buf.resize(9 * m);
                float* const x[3] = {buf.data(), buf.data() + m, buf.data() + 2 * m};
                float* const u[3] = {buf.data() + 3 * m, buf.data() + 4 * m, buf.data() + 5 * m};
                float* const p[3] = {buf.data() + 6 * m, buf.data() + 7 * m, buf.data() + 8 * m};
                for (size_t q = 0; q < m; ++q) {
                    const Vec3d xf = g.face_center(a, at[q], j, k);
                    for (int c = 0; c < 3; ++c) x[c][q] = float(xf[c]);
                }
                simd::G2PArgs args = base;
                args.x = x[0]; args.y = x[1]; args.z = x[2];
                simd::sample_mac(args, 0, m, u);
                for (size_t q = 0; q < m; ++q)
                    for (int c = 0; c < 3; ++c) p[c][q] = x[c][q] - float(0.5 * dt) * u[c][q];
                args.x = p[0]; args.y = p[1]; args.z = p[2];
                simd::sample_mac(args, 0, m, u);
                for (size_t q = 0; q < m; ++q)
                    for (int c = 0; c < 3; ++c) p[c][q] = x[c][q] - float(dt) * u[c][q];
                simd::sample_mac(args, 0, m, u);
                for (size_t q = 0; q < m; ++q) out(at[q], j, k) = u[a][q];
            });
        }
        return carried_speed(carried);
    }
#endif
    for (int a = 0; a < 3; ++a) {
        Array3<float>& out = carried[a];
        for_deep_faces(band, g, a, [&](int i, int j, int k, size_t f, bool) {
            const Vec3d x = g.face_center(a, i, j, k);
            const Vec3d mid = x - face_velocity(vel, a, i, j, k) * (0.5 * dt);
            const Vec3d from = x - sample_velocity(vel, g, mid) * dt;
            out[f] = float(sample_component(vel[a], a, velocity_stencil(g, from)));
        });
    }
    return carried_speed(carried);
}

void liquid_velocity_on_grid_faces(const std::vector<LiquidSource>& liquids, const Array3<uint8_t>& band,
                                   const GridSpec& g, MacVelocity& vel, FaceFlags& valid) {
    for (int a = 0; a < 3; ++a)
        for_deep_faces(band, g, a, [&](int i, int j, int k, size_t f, bool replace) {
            if (!replace && valid[a][f]) return;
            const Vec3d x = g.face_center(a, i, j, k);
            // The liquid holding the face's centre or, where a shape's inside test and its
            // distance disagree there (a mesh's), one of the two cells' centres.
            Vec3d at[3] = {x, x, x};
            at[1][a] -= 0.5 * g.dx;
            at[2][a] += 0.5 * g.dx;
            for (const Vec3d& p : at)
                if (const LiquidSource* src = liquid_at(liquids, p)) {
                    vel[a][f] = float(src->velocity_at(x)[a]);
                    valid[a][f] = 1;
                    return;
                }
        });
}

void liquid_attributes_in_deep_cells(const std::vector<LiquidSource>& liquids, const Array3<uint8_t>& band,
                                     const GridSpec& g, BandAttributes& attr) {
    if (!attr.mask || int(attr.field.size()) != attr.channels()) return;
    parallel_rows(g.n.y, g.n.z, [&](int j, int k) {
        for (int i = 0; i < g.n.x; ++i) {
            const size_t c = g.cell_index(i, j, k);
            if (!(band[c] & kBandDeep)) continue;
            const LiquidSource* l = liquid_at(liquids, g.cell_center(i, j, k));
            if (!l) continue;
            float v[5];
            int n = 0;
            if (attr.mask & kAttrAge) v[n++] = 0.0f;
            if (attr.mask & kAttrSource) v[n++] = float(l - liquids.data());
            if (attr.mask & kAttrColor)
                for (int ch = 0; ch < 3; ++ch) v[n++] = liquid_color(*l, ch);
            for (int ch = 0; ch < n; ++ch) attr.field[size_t(ch)][c] = v[ch];
        }
    });
}

void use_carried_velocity(const Array3<uint8_t>& band, const MacVelocity& carried, const GridSpec& g, MacVelocity& vel,
                          FaceFlags& valid) {
    if (carried.u.size() != g.face_size(0)) return;
    for (int a = 0; a < 3; ++a)
        for_deep_faces(band, g, a, [&](int, int, int, size_t f, bool replace) {
            const float v = carried[a][f];
            if (v != v || (!replace && valid[a][f])) return;  // not carried (NaN), or P2G's
            vel[a][f] = v;
            valid[a][f] = 1;
        });
}

Vec3d carried_speed(const MacVelocity& carried) {
    Vec3d m;
    for (int a = 0; a < 3; ++a) {
        const Array3<float>& c = carried[a];
        m[a] = parallel_max(c.count(), [&](size_t f) {
            const float v = std::abs(c[f]);
            return v == v ? double(v) : 0.0;
        });
    }
    return m;
}

double deep_kinetic_energy(const Array3<uint8_t>& band, const MacVelocity& vel, const GridSpec& g, double density) {
    const Index3 n = g.n;
    const double sum = parallel_sum(g.cell_count(), [&](size_t c) {
        if (!(band[c] & kBandDeep)) return 0.0;
        const auto [i, j, k] = unflat_index(n, c);
        const double u = 0.5 * (double(vel.u(i, j, k)) + vel.u(i + 1, j, k));
        const double v = 0.5 * (double(vel.v(i, j, k)) + vel.v(i, j + 1, k));
        const double w = 0.5 * (double(vel.w(i, j, k)) + vel.w(i, j, k + 1));
        return u * u + v * v + w * w;
    });
    return 0.5 * density * g.dx * g.dx * g.dx * sum;
}

}  // namespace flipsim

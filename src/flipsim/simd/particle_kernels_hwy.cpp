// Highway kernels of simd/particle_kernels.h, compiled once per target (foreach_target.h
// includes this file again for each) and dispatched at run time to the best the CPU has.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "flipsim/simd/particle_kernels_hwy.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/cache_control.h>
#include <hwy/highway.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>

#include "flipsim/simd/particle_kernels.h"

HWY_BEFORE_NAMESPACE();
namespace flipsim::simd {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

using DF = hn::ScalableTag<float>;
using DI = hn::RebindToSigned<DF>;
using VF = hn::Vec<DF>;
using VI = hn::Vec<DI>;

/// One axis of a trilinear stencil on a lattice of n samples, X already shifted by the
/// lattice offset: sample_at's clamping (NaN to the first sample, never out of bounds).
struct Axis {
    VI b;
    VF f;
};
HWY_INLINE Axis axis(DF d, VF x, int n) {
    const DI di;
    x = hn::IfThenElse(hn::Ge(x, hn::Zero(d)), x, hn::Zero(d));  // also NaN
    x = hn::Min(x, hn::Set(d, float(std::max(n - 1, 0))));
    const VI b = hn::Min(hn::ConvertTo(di, x), hn::Set(di, std::max(n - 2, 0)));
    return {b, hn::Sub(x, hn::ConvertTo(d, b))};
}

/// Stencils of one point for the three MAC components: per axis, on the face lattice (n + 1
/// samples, offset 0) and on the cell-centre lattice (n samples, offset ½).
struct Stencils {
    Axis face[3], centre[3];
};
HWY_INLINE Stencils stencils(DF d, const G2PArgs& a, VF X, VF Y, VF Z) {
    // The u array has n.x + 1 samples along x and n.y, n.z along the others.
    const int n[3] = {a.vel[0].n[0] - 1, a.vel[0].n[1], a.vel[0].n[2]};
    const VF P[3] = {X, Y, Z};
    const VF half = hn::Set(d, 0.5f);
    Stencils s;
    for (int k = 0; k < 3; ++k) {
        s.face[k] = axis(d, P[k], n[k] + 1);
        s.centre[k] = axis(d, hn::Sub(P[k], half), n[k]);
    }
    return s;
}

/// Where component c's stencil starts in its array, and its corner offsets.
struct Corners {
    VI base;
    int di, dj, dk;
    VF fx, fy, fz;
};
HWY_INLINE Corners corners(DI di, const FaceArray& arr, int c, const Stencils& s) {
    const Axis& X = c == 0 ? s.face[0] : s.centre[0];
    const Axis& Y = c == 1 ? s.face[1] : s.centre[1];
    const Axis& Z = c == 2 ? s.face[2] : s.centre[2];
    const int sy = arr.n[0], sz = arr.n[0] * arr.n[1];
    Corners k;
    k.base = hn::Add(X.b, hn::Add(hn::Mul(Y.b, hn::Set(di, sy)), hn::Mul(Z.b, hn::Set(di, sz))));
    k.di = arr.n[0] > 1 ? 1 : 0;
    k.dj = arr.n[1] > 1 ? sy : 0;
    k.dk = arr.n[2] > 1 ? sz : 0;
    k.fx = X.f;
    k.fy = Y.f;
    k.fz = Z.f;
    return k;
}

HWY_INLINE VF lerp(VF a, VF b, VF t) { return hn::MulAdd(hn::Sub(b, a), t, a); }

/// The eight corner values of a trilinear stencil: p[4 dz + 2 dy + dx]. The two corners of an
/// x-edge are adjacent floats (k.di = 1; 0 only on a one-sample axis).
HWY_INLINE void gather_corners(DF d, const float* data, const Corners& k, VF p[8]) {
    const DI di;
#if HWY_TARGET == HWY_AVX2
    // AVX2 gathers are microcoded, about one load's worth of uops per element and more (Zen 2:
    // the G2P stage spent 70 % of its time in them). Each x-edge is one 64-bit load per lane
    // instead: eight loads, two inserts and two shuffles give both corners' vectors, half the
    // loads of two gathers and far fewer uops. The values, and so every result, are the same.
    if (k.di == 1) {
        alignas(32) int32_t ix[8];
        hn::Store(k.base, di, ix);
        const float* rows[4] = {data, data + k.dj, data + k.dk, data + k.dj + k.dk};
        for (int q = 0; q < 4; ++q) {
            const float* r = rows[q];
            auto pairs = [&](int l0, int l1) {
                const __m128 lo = _mm_loadl_pi(_mm_setzero_ps(), reinterpret_cast<const __m64*>(r + ix[l0]));
                return _mm_loadh_pi(lo, reinterpret_cast<const __m64*>(r + ix[l1]));
            };
            // [lanes 0, 1 | lanes 4, 5] and [lanes 2, 3 | lanes 6, 7], each lane's (x, x + 1):
            // the in-lane shuffles then put lanes 0..7 in order.
            const __m256 g0 = _mm256_insertf128_ps(_mm256_castps128_ps256(pairs(0, 1)), pairs(4, 5), 1);
            const __m256 g1 = _mm256_insertf128_ps(_mm256_castps128_ps256(pairs(2, 3)), pairs(6, 7), 1);
            p[2 * q] = VF{_mm256_shuffle_ps(g0, g1, _MM_SHUFFLE(2, 0, 2, 0))};
            p[2 * q + 1] = VF{_mm256_shuffle_ps(g0, g1, _MM_SHUFFLE(3, 1, 3, 1))};
        }
        return;
    }
#elif HWY_ARCH_X86 && HWY_TARGET <= HWY_AVX3 && HWY_MAX_BYTES == 64
    // AVX-512 (512-bit vectors): both corners of each x-edge by one 64-bit element per lane,
    // two 8-lane gathers and two permutes instead of two 16-lane gathers: half the gathered
    // elements, which is what a gather costs. The same values, so the same results.
    if (k.di == 1) {
        const __m512i base = k.base.raw;
        const __m256i lo = _mm512_castsi512_si256(base), hi = _mm512_extracti64x4_epi64(base, 1);
        const __m512i even = _mm512_set_epi32(30, 28, 26, 24, 22, 20, 18, 16, 14, 12, 10, 8, 6, 4, 2, 0);
        const __m512i odd = _mm512_add_epi32(even, _mm512_set1_epi32(1));
        const float* rows[4] = {data, data + k.dj, data + k.dk, data + k.dj + k.dk};
        for (int q = 0; q < 4; ++q) {
            // Scale 4: lane l reads the 8 bytes at rows[q] + index[l] floats.
            const __m512 g0 = _mm512_castpd_ps(_mm512_i32gather_pd(lo, rows[q], 4));
            const __m512 g1 = _mm512_castpd_ps(_mm512_i32gather_pd(hi, rows[q], 4));
            p[2 * q] = VF{_mm512_permutex2var_ps(g0, even, g1)};
            p[2 * q + 1] = VF{_mm512_permutex2var_ps(g0, odd, g1)};
        }
        return;
    }
#endif
    const VI i000 = k.base, i010 = hn::Add(k.base, hn::Set(di, k.dj));
    const VI i001 = hn::Add(k.base, hn::Set(di, k.dk)), i011 = hn::Add(i010, hn::Set(di, k.dk));
    const VI dx = hn::Set(di, k.di);
    const VI at[4] = {i000, i010, i001, i011};
    for (int q = 0; q < 4; ++q) {
        p[2 * q] = hn::GatherIndex(d, data, at[q]);
        p[2 * q + 1] = hn::GatherIndex(d, data, hn::Add(at[q], dx));
    }
}

HWY_INLINE VF trilinear(DF d, const float* data, const Corners& k) {
    VF p[8];
    gather_corners(d, data, k, p);
    const VF c00 = lerp(p[0], p[1], k.fx), c10 = lerp(p[2], p[3], k.fx);
    const VF c01 = lerp(p[4], p[5], k.fx), c11 = lerp(p[6], p[7], k.fx);
    return lerp(lerp(c00, c10, k.fy), lerp(c01, c11, k.fy), k.fz);
}

/// trilinear() and its gradient per grid unit (sample_component_gradient's formulas).
HWY_INLINE VF trilinear_gradient(DF d, const float* data, const Corners& k, VF g[3]) {
    VF p[8];
    gather_corners(d, data, k, p);
    const VF &p000 = p[0], &p100 = p[1], &p010 = p[2], &p110 = p[3];
    const VF &p001 = p[4], &p101 = p[5], &p011 = p[6], &p111 = p[7];
    const VF c00 = lerp(p000, p100, k.fx), c10 = lerp(p010, p110, k.fx);
    const VF c01 = lerp(p001, p101, k.fx), c11 = lerp(p011, p111, k.fx);
    const VF e0 = lerp(c00, c10, k.fy), e1 = lerp(c01, c11, k.fy);
    g[0] = lerp(lerp(hn::Sub(p100, p000), hn::Sub(p110, p010), k.fy), lerp(hn::Sub(p101, p001), hn::Sub(p111, p011), k.fy), k.fz);
    g[1] = lerp(hn::Sub(c10, c00), hn::Sub(c11, c01), k.fz);
    g[2] = hn::Sub(e1, e0);
    return lerp(e0, e1, k.fz);
}

struct V3 {
    VF x, y, z;
};

/// The new velocity at grid-unit points P.
HWY_INLINE V3 velocity(DF d, const G2PArgs& a, const V3& P) {
    const DI di;
    const Stencils s = stencils(d, a, P.x, P.y, P.z);
    return {trilinear(d, a.vel[0].data, corners(di, a.vel[0], 0, s)),
            trilinear(d, a.vel[1].data, corners(di, a.vel[1], 1, s)),
            trilinear(d, a.vel[2].data, corners(di, a.vel[2], 2, s))};
}

/// World positions in grid units, where G2P samples.
HWY_INLINE V3 grid_units(DF d, const G2PArgs& a, VF px, VF py, VF pz) {
    const VF inv = hn::Set(d, a.inv_dx);
    return {hn::Mul(hn::Sub(px, hn::Set(d, a.origin[0])), inv), hn::Mul(hn::Sub(py, hn::Set(d, a.origin[1])), inv),
            hn::Mul(hn::Sub(pz, hn::Set(d, a.origin[2])), inv)};
}

/// G2P and advection of one vector of particles at ptr offset i of the given channels.
HWY_INLINE void g2p_vector(DF d, const G2PArgs& a, float* x, float* y, float* z, float* vx, float* vy,
                           float* vz, float* sx, float* sy, float* sz, float* const* aff) {
    const DI di;
    const VF inv = hn::Set(d, a.inv_dx);
    const VF px = hn::LoadU(d, x), py = hn::LoadU(d, y), pz = hn::LoadU(d, z);
    // Positions in grid units for the sampling; the step itself is taken in world units.
    const V3 P = grid_units(d, a, px, py, pz);
    const Stencils s = stencils(d, a, P.x, P.y, P.z);
    VF un[3], v[3];
    const VF vp[3] = {hn::LoadU(d, vx), hn::LoadU(d, vy), hn::LoadU(d, vz)};
    const VF keep = hn::Set(d, 1.0f - a.flip), r = hn::Set(d, a.flip);
    for (int c = 0; c < 3; ++c) {
        const Corners k = corners(di, a.vel[c], c, s);
        if (aff) {  // APIC: the gradient too, per metre
            VF g[3];
            un[c] = trilinear_gradient(d, a.vel[c].data, k, g);
            for (int e = 0; e < 3; ++e) hn::StoreU(hn::Mul(g[e], inv), d, aff[3 * c + e]);
        } else {
            un[c] = trilinear(d, a.vel[c].data, k);
        }
        v[c] = hn::Mul(un[c], keep);
        if (a.flip > 0.0f) {
            const VF uo = trilinear(d, a.old[c].data, k);
            v[c] = hn::MulAdd(hn::Sub(hn::Add(vp[c], un[c]), uo), r, v[c]);
        }
    }
    hn::StoreU(v[0], d, vx);
    hn::StoreU(v[1], d, vy);
    hn::StoreU(v[2], d, vz);
    if (sx) {
        hn::StoreU(px, d, sx);
        hn::StoreU(py, d, sy);
        hn::StoreU(pz, d, sz);
    }
    // The scheme's stages in grid units: k·dt/dx moves a grid-unit point.
    const V3 k1{un[0], un[1], un[2]};
    auto at = [&](const V3& k, float h) {  // P + k·h/dx
        const VF t = hn::Set(d, h * a.inv_dx);
        return V3{hn::MulAdd(k.x, t, P.x), hn::MulAdd(k.y, t, P.y), hn::MulAdd(k.z, t, P.z)};
    };
    V3 step;  // the velocity the whole step moves with
    const float dt = a.dt;
    switch (a.scheme) {
        case 0: step = k1; break;
        case 1: step = velocity(d, a, at(k1, 0.5f * dt)); break;
        case 2: {
            const V3 k2 = velocity(d, a, at(k1, 0.5f * dt));
            const V3 k3 = velocity(d, a, at(k2, 0.75f * dt));
            const VF c1 = hn::Set(d, 2.0f / 9.0f), c2 = hn::Set(d, 3.0f / 9.0f), c3 = hn::Set(d, 4.0f / 9.0f);
            step = {hn::MulAdd(k3.x, c3, hn::MulAdd(k2.x, c2, hn::Mul(k1.x, c1))),
                    hn::MulAdd(k3.y, c3, hn::MulAdd(k2.y, c2, hn::Mul(k1.y, c1))),
                    hn::MulAdd(k3.z, c3, hn::MulAdd(k2.z, c2, hn::Mul(k1.z, c1)))};
            break;
        }
        default: {
            const V3 k2 = velocity(d, a, at(k1, 0.5f * dt));
            const V3 k3 = velocity(d, a, at(k2, 0.5f * dt));
            const V3 k4 = velocity(d, a, at(k3, dt));
            const VF sixth = hn::Set(d, 1.0f / 6.0f), third = hn::Set(d, 1.0f / 3.0f);
            step = {hn::MulAdd(hn::Add(k1.x, k4.x), sixth, hn::Mul(hn::Add(k2.x, k3.x), third)),
                    hn::MulAdd(hn::Add(k1.y, k4.y), sixth, hn::Mul(hn::Add(k2.y, k3.y), third)),
                    hn::MulAdd(hn::Add(k1.z, k4.z), sixth, hn::Mul(hn::Add(k2.z, k3.z), third))};
            break;
        }
    }
    const VF vdt = hn::Set(d, dt);
    hn::StoreU(hn::MulAdd(step.x, vdt, px), d, x);
    hn::StoreU(hn::MulAdd(step.y, vdt, py), d, y);
    hn::StoreU(hn::MulAdd(step.z, vdt, pz), d, z);
}

void G2PAdvect(const G2PArgs& a, size_t begin, size_t end) {
    const DF d;
    const size_t N = hn::Lanes(d);
    size_t i = begin;
    const bool apic = a.affine[0] != nullptr;
    float* aff[9];
    for (; i + N <= end; i += N) {
        if (apic)
            for (int c = 0; c < 9; ++c) aff[c] = a.affine[c] + i;
        g2p_vector(d, a, a.x + i, a.y + i, a.z + i, a.vx + i, a.vy + i, a.vz + i, a.sx ? a.sx + i : nullptr,
                   a.sy ? a.sy + i : nullptr, a.sz ? a.sz + i : nullptr, apic ? aff : nullptr);
    }
    if (i == end) return;
    // The tail: a full vector padded with copies of its first particle, stored back in part.
    constexpr size_t kMax = HWY_MAX_BYTES / sizeof(float);
    HWY_ALIGN float buf[9][kMax];
    float* const src[6] = {a.x, a.y, a.z, a.vx, a.vy, a.vz};
    const size_t m = end - i;
    for (int c = 0; c < 6; ++c)
        for (size_t l = 0; l < N; ++l) buf[c][l] = src[c][i + (l < m ? l : 0)];
    HWY_ALIGN float abuf[9][kMax];
    for (int c = 0; c < 9; ++c) aff[c] = abuf[c];
    g2p_vector(d, a, buf[0], buf[1], buf[2], buf[3], buf[4], buf[5], buf[6], buf[7], buf[8], apic ? aff : nullptr);
    for (int c = 0; c < 6; ++c) std::copy(buf[c], buf[c] + m, src[c] + i);
    if (apic)
        for (int c = 0; c < 9; ++c) std::copy(abuf[c], abuf[c] + m, a.affine[c] + i);
    if (a.sx) {
        std::copy(buf[6], buf[6] + m, a.sx + i);
        std::copy(buf[7], buf[7] + m, a.sy + i);
        std::copy(buf[8], buf[8] + m, a.sz + i);
    }
}

/// I(vel) at the particles [begin, end): the trilinear samples G2P takes, without the blend or
/// a step. Written to out[c][q - begin].
void SampleMac(const G2PArgs& a, size_t begin, size_t end, float* const out[3]) {
    const DF d;
    const size_t N = hn::Lanes(d);
    auto one = [&](const float* x, const float* y, const float* z, float* u0, float* u1, float* u2) {
        const V3 u = velocity(d, a, grid_units(d, a, hn::LoadU(d, x), hn::LoadU(d, y), hn::LoadU(d, z)));
        hn::StoreU(u.x, d, u0);
        hn::StoreU(u.y, d, u1);
        hn::StoreU(u.z, d, u2);
    };
    size_t i = begin;
    for (; i + N <= end; i += N)
        one(a.x + i, a.y + i, a.z + i, out[0] + (i - begin), out[1] + (i - begin), out[2] + (i - begin));
    if (i == end) return;
    // The tail: a full vector padded with copies of its first particle.
    constexpr size_t kMax = HWY_MAX_BYTES / sizeof(float);
    HWY_ALIGN float buf[6][kMax];
    const float* const src[3] = {a.x, a.y, a.z};
    const size_t m = end - i;
    for (int c = 0; c < 3; ++c)
        for (size_t l = 0; l < N; ++l) buf[c][l] = src[c][i + (l < m ? l : 0)];
    one(buf[0], buf[1], buf[2], buf[3], buf[4], buf[5]);
    for (int c = 0; c < 3; ++c) std::copy(buf[3 + c], buf[3 + c] + m, out[c] + (i - begin));
}

void KernelSum(const float* px, const float* py, const float* pz, size_t count, const uint32_t* spans, int nspans,
               const double x[3], double R2, double inv_R2, double out[4]) {
    const DF d;
    const size_t N = hn::Lanes(d);
    const VF cx = hn::Set(d, float(x[0])), cy = hn::Set(d, float(x[1])), cz = hn::Set(d, float(x[2]));
    const VF r2 = hn::Set(d, float(R2)), ir2 = hn::Set(d, float(inv_R2)), one = hn::Set(d, 1.0f);
    VF sw = hn::Zero(d), sx = hn::Zero(d), sy = hn::Zero(d), sz = hn::Zero(d);
    auto add = [&](VF ex, VF ey, VF ez, hn::Mask<DF> live) {
        const VF d2 = hn::MulAdd(ez, ez, hn::MulAdd(ey, ey, hn::Mul(ex, ex)));
        const VF t = hn::NegMulAdd(d2, ir2, one);  // 1 - d²/R²
        const VF w = hn::IfThenElseZero(hn::And(live, hn::Lt(d2, r2)), hn::Mul(hn::Mul(t, t), t));
        sw = hn::Add(sw, w);
        sx = hn::MulAdd(w, ex, sx);
        sy = hn::MulAdd(w, ey, sy);
        sz = hn::MulAdd(w, ez, sz);
    };
    for (int s = 0; s < nspans; ++s) {
        size_t q = spans[2 * s];
        const size_t e = spans[2 * s + 1];
        for (; q + N <= e; q += N)
            add(hn::Sub(hn::LoadU(d, px + q), cx), hn::Sub(hn::LoadU(d, py + q), cy),
                hn::Sub(hn::LoadU(d, pz + q), cz), hn::FirstN(d, N));
        if (q < e && q + N <= count) {
            // The tail as a whole vector of the arrays, its lanes past the span zeroed (they
            // hold other particles) and masked off: the same lanes, the same sums, as the copy.
            const auto m = hn::FirstN(d, e - q);
            add(hn::Sub(hn::IfThenElseZero(m, hn::LoadU(d, px + q)), cx),
                hn::Sub(hn::IfThenElseZero(m, hn::LoadU(d, py + q)), cy),
                hn::Sub(hn::IfThenElseZero(m, hn::LoadU(d, pz + q)), cz), m);
        } else if (q < e) {
            // The arrays' last tail from a padded copy: MaskedLoad below AVX2 is a full (aligned) load.
            constexpr size_t kMax = HWY_MAX_BYTES / sizeof(float);
            HWY_ALIGN float bx[kMax] = {}, by[kMax] = {}, bz[kMax] = {};
            const size_t m = e - q;
            std::copy(px + q, px + e, bx);
            std::copy(py + q, py + e, by);
            std::copy(pz + q, pz + e, bz);
            add(hn::Sub(hn::Load(d, bx), cx), hn::Sub(hn::Load(d, by), cy), hn::Sub(hn::Load(d, bz), cz), hn::FirstN(d, m));
        }
    }
    out[0] = double(hn::GetLane(hn::SumOfLanes(d, sw)));
    out[1] = double(hn::GetLane(hn::SumOfLanes(d, sx)));
    out[2] = double(hn::GetLane(hn::SumOfLanes(d, sy)));
    out[3] = double(hn::GetLane(hn::SumOfLanes(d, sz)));
}

/// The tracked surface's RK2 step along one row: the first velocity at the cell centres is the
/// mean of each axis's two faces (unit-stride loads), the second the trilinear one at the
/// midpoints, and phi is sampled trilinearly on the cell lattice at the departure points.
size_t AdvectSurfaceRow(const G2PArgs& a, const float* phi, const int* n, int j, int k, float skip, bool inside, float* out) {
    const DF d;
    const DI di;
    const size_t N = hn::Lanes(d);
    const size_t nx = size_t(n[0]), ny = size_t(n[1]), nz = size_t(n[2]);
    const size_t done = nx / N * N;
    const size_t row = size_t(j) + ny * size_t(k);
    const float* prow = phi + row * nx;
    float* orow = out + row * nx;
    const float* u = a.vel[0].data + row * (nx + 1);
    const float* v0 = a.vel[1].data + nx * (size_t(j) + (ny + 1) * size_t(k));
    const float* v1 = v0 + nx;
    const float* w0 = a.vel[2].data + row * nx;
    const float* w1 = w0 + nx * ny;
    const VF half = hn::Set(d, 0.5f), sk = hn::Set(d, skip);
    const VF hdt = hn::Set(d, 0.5f * a.dt * a.inv_dx), dtg = hn::Set(d, a.dt * a.inv_dx);
    const VF Y = hn::Set(d, float(j) + 0.5f), Z = hn::Set(d, float(k) + 0.5f);
    for (size_t i = 0; i < done; i += N) {
        const VF ph = hn::LoadU(d, prow + i);
        // NaN advected, as the scalar code does; with `inside` the liquid side is advected all through.
        const auto band = hn::Not(hn::Ge(inside ? ph : hn::Abs(ph), sk));
        if (hn::AllFalse(d, band)) {
            hn::StoreU(ph, d, orow + i);
            continue;
        }
        const VF X = hn::Add(hn::ConvertTo(d, hn::Iota(di, int32_t(i))), half);
        const VF ux = hn::Mul(half, hn::Add(hn::LoadU(d, u + i), hn::LoadU(d, u + i + 1)));
        const VF vy = hn::Mul(half, hn::Add(hn::LoadU(d, v0 + i), hn::LoadU(d, v1 + i)));
        const VF wz = hn::Mul(half, hn::Add(hn::LoadU(d, w0 + i), hn::LoadU(d, w1 + i)));
        const V3 mid{hn::NegMulAdd(ux, hdt, X), hn::NegMulAdd(vy, hdt, Y), hn::NegMulAdd(wz, hdt, Z)};
        const V3 u2 = velocity(d, a, mid);
        const VF bx = hn::NegMulAdd(u2.x, dtg, X), by = hn::NegMulAdd(u2.y, dtg, Y), bz = hn::NegMulAdd(u2.z, dtg, Z);
        const Axis ax = axis(d, hn::Sub(bx, half), n[0]), ay = axis(d, hn::Sub(by, half), n[1]),
                   az = axis(d, hn::Sub(bz, half), n[2]);
        Corners c;
        c.base = hn::Add(ax.b, hn::Add(hn::Mul(ay.b, hn::Set(di, int32_t(nx))), hn::Mul(az.b, hn::Set(di, int32_t(nx * ny)))));
        c.di = nx > 1 ? 1 : 0;
        c.dj = ny > 1 ? int(nx) : 0;
        c.dk = nz > 1 ? int(nx * ny) : 0;
        c.fx = ax.f;
        c.fy = ay.f;
        c.fz = az.f;
        // Weights t·b + (1 - t)·a, exact at t = 0 and 1 (the plain lerp's b - a rounds), so a
        // departure point on a cell centre, as at rest, returns its value bit for bit.
        VF p[8];
        gather_corners(d, phi, c, p);
        auto mix = [](VF x0, VF x1, VF t) { return hn::MulAdd(t, x1, hn::NegMulAdd(t, x0, x0)); };
        const VF c00 = mix(p[0], p[1], c.fx), c10 = mix(p[2], p[3], c.fx);
        const VF c01 = mix(p[4], p[5], c.fx), c11 = mix(p[6], p[7], c.fx);
        const VF val = mix(mix(c00, c10, c.fy), mix(c01, c11, c.fy), c.fz);
        hn::StoreU(hn::IfThenElse(band, val, ph), d, orow + i);
    }
    return done;
}

/// Two points per pass over the offsets, so each load feeds both (eight accumulators).
void KernelSumsAt(const float* ex, const float* ey, const float* ez, size_t n, const float* o, int nv, float inv_R2,
                  float* out) {
    // At most 16 lanes: n is a multiple of kKernelSumPad (16), whatever the vector length.
    const hn::CappedTag<float, 16> d;
    using VK = hn::Vec<decltype(d)>;
    const size_t N = hn::Lanes(d);
    const VK ir2 = hn::Set(d, inv_R2), one = hn::Set(d, 1.0f), zero = hn::Zero(d);
    for (int v0 = 0; v0 < nv; v0 += 2) {
        const int v1 = std::min(v0 + 1, nv - 1);  // an odd count computes its last point twice
        const VK ax = hn::Set(d, o[3 * v0]), ay = hn::Set(d, o[3 * v0 + 1]), az = hn::Set(d, o[3 * v0 + 2]);
        const VK bx = hn::Set(d, o[3 * v1]), by = hn::Set(d, o[3 * v1 + 1]), bz = hn::Set(d, o[3 * v1 + 2]);
        VK aw = zero, asx = zero, asy = zero, asz = zero, bw = zero, bsx = zero, bsy = zero, bsz = zero;
        for (size_t q = 0; q < n; q += N) {
            const VK x = hn::LoadU(d, ex + q), y = hn::LoadU(d, ey + q), z = hn::LoadU(d, ez + q);
            const VK adx = hn::Sub(x, ax), ady = hn::Sub(y, ay), adz = hn::Sub(z, az);
            const VK bdx = hn::Sub(x, bx), bdy = hn::Sub(y, by), bdz = hn::Sub(z, bz);
            const VK ad2 = hn::MulAdd(adz, adz, hn::MulAdd(ady, ady, hn::Mul(adx, adx)));
            const VK bd2 = hn::MulAdd(bdz, bdz, hn::MulAdd(bdy, bdy, hn::Mul(bdx, bdx)));
            const VK at = hn::Max(zero, hn::NegMulAdd(ad2, ir2, one));
            const VK bt = hn::Max(zero, hn::NegMulAdd(bd2, ir2, one));
            const VK awq = hn::Mul(hn::Mul(at, at), at), bwq = hn::Mul(hn::Mul(bt, bt), bt);
            aw = hn::Add(aw, awq);
            asx = hn::MulAdd(awq, x, asx);
            asy = hn::MulAdd(awq, y, asy);
            asz = hn::MulAdd(awq, z, asz);
            bw = hn::Add(bw, bwq);
            bsx = hn::MulAdd(bwq, x, bsx);
            bsy = hn::MulAdd(bwq, y, bsy);
            bsz = hn::MulAdd(bwq, z, bsz);
        }
        float* a = out + 4 * v0;
        a[0] = hn::GetLane(hn::SumOfLanes(d, aw));
        a[1] = hn::GetLane(hn::SumOfLanes(d, asx));
        a[2] = hn::GetLane(hn::SumOfLanes(d, asy));
        a[3] = hn::GetLane(hn::SumOfLanes(d, asz));
        float* b = out + 4 * v1;
        b[0] = hn::GetLane(hn::SumOfLanes(d, bw));
        b[1] = hn::GetLane(hn::SumOfLanes(d, bsx));
        b[2] = hn::GetLane(hn::SumOfLanes(d, bsy));
        b[3] = hn::GetLane(hn::SumOfLanes(d, bsz));
    }
}

/// The kernel's ten moments at the offsets' origin and the count of w > 0 (one point: eleven
/// accumulators).
void KernelMomentsAt(const float* ex, const float* ey, const float* ez, size_t n, float inv_R2, float* out) {
    const hn::CappedTag<float, 16> d;
    using VK = hn::Vec<decltype(d)>;
    const size_t N = hn::Lanes(d);
    const VK ir2 = hn::Set(d, inv_R2), one = hn::Set(d, 1.0f), zero = hn::Zero(d);
    VK s[11] = {zero, zero, zero, zero, zero, zero, zero, zero, zero, zero, zero};
    for (size_t q = 0; q < n; q += N) {
        const VK x = hn::LoadU(d, ex + q), y = hn::LoadU(d, ey + q), z = hn::LoadU(d, ez + q);
        const VK d2 = hn::MulAdd(z, z, hn::MulAdd(y, y, hn::Mul(x, x)));
        const VK t = hn::Max(zero, hn::NegMulAdd(d2, ir2, one));
        const VK w = hn::Mul(hn::Mul(t, t), t);
        const VK wx = hn::Mul(w, x), wy = hn::Mul(w, y), wz = hn::Mul(w, z);
        s[0] = hn::Add(s[0], w);
        s[1] = hn::Add(s[1], wx);
        s[2] = hn::Add(s[2], wy);
        s[3] = hn::Add(s[3], wz);
        s[4] = hn::MulAdd(wx, x, s[4]);
        s[5] = hn::MulAdd(wy, y, s[5]);
        s[6] = hn::MulAdd(wz, z, s[6]);
        s[7] = hn::MulAdd(wx, y, s[7]);
        s[8] = hn::MulAdd(wx, z, s[8]);
        s[9] = hn::MulAdd(wy, z, s[9]);
        s[10] = hn::Add(s[10], hn::IfThenElseZero(hn::Gt(t, zero), one));
    }
    for (int m = 0; m < 11; ++m) out[m] = hn::GetLane(hn::SumOfLanes(d, s[m]));
}

/// P2G's lower sample along one axis, vectorized: bitwise stages/p2g.cpp's lower_sample.
HWY_INLINE void lower_sample(DF d, VF X, int faces, int* b, float* f) {
    const DI di;
    X = hn::Min(hn::Max(X, hn::Set(d, -1.0f)), hn::Set(d, float(faces)));
    const VI bi = hn::Min(hn::ConvertTo(di, hn::Floor(X)), hn::Set(di, faces - 1));
    hn::Store(bi, di, b);
    hn::Store(hn::Sub(X, hn::ConvertTo(d, bi)), d, f);
}

/// How far ahead of the particle being read P2G prefetches (particles; 1 KB per channel).
constexpr size_t kPrefetchAhead = 256;
HWY_INLINE const float* ahead(const float* p) {
    return reinterpret_cast<const float*>(reinterpret_cast<uintptr_t>(p) + kPrefetchAhead * sizeof(float));
}

void P2GScatter(const P2GTile& t, uint32_t begin, uint32_t end) {
    const DF d;
    const size_t N = hn::Lanes(d);
    constexpr size_t kMax = HWY_MAX_BYTES / sizeof(float);
    // Per axis: the face lattice's lower sample [axis] and the centre lattice's [3 + axis].
    HWY_ALIGN int bs[6][kMax];
    HWY_ALIGN float fs[6][kMax];
    const float* const pos[3] = {t.x, t.y, t.z};
    const float* const vel[3] = {t.vx, t.vy, t.vz};
    const VF half = hn::Set(d, 0.5f), inv = hn::Set(d, t.inv_dx);
    for (size_t q0 = begin; q0 < end; q0 += N) {
        const size_t m = std::min(N, size_t(end) - q0);
        // A tile reads its particles as one run per slab of its rows of cells (18 runs), which
        // the hardware prefetcher does not follow far enough ahead: the loads of the positions
        // and velocities were a sixth of the kernel's time. The address is formed as an integer:
        // near the arrays' end it lies past them (a prefetch never faults).
        for (int k = 0; k < 3; ++k) {
            hwy::Prefetch(ahead(pos[k] + q0));
            hwy::Prefetch(ahead(vel[k] + q0));
        }
        // The stencils of N particles at once; then each particle's scatter, in order.
        for (int k = 0; k < 3; ++k) {
            // A tail from a padded copy (a masked load below AVX2 is a full aligned load).
            HWY_ALIGN float tail[kMax] = {};
            const float* src = pos[k] + q0;
            if (m < N) {
                std::copy(src, src + m, tail);
                src = tail;
            }
            const VF X = hn::Mul(hn::Sub(hn::LoadU(d, src), hn::Set(d, t.origin[k])), inv);
            lower_sample(d, X, t.n[k] + 1, bs[k], fs[k]);
            lower_sample(d, hn::Sub(X, half), t.n[k], bs[3 + k], fs[3 + k]);
        }
        for (size_t l = 0; l < m; ++l) {
            for (int a = 0; a < 3; ++a) {
                if (!t.has(a)) continue;
                int bi[3];
                float fr[3];
                for (int k = 0; k < 3; ++k) {
                    bi[k] = bs[k == a ? k : 3 + k][l];
                    fr[k] = fs[k == a ? k : 3 + k][l];
                }
                float* const corner = t.corner(a, bi);
                if (!corner) continue;
                const float v = vel[a][q0 + l];
#if HWY_TARGET == HWY_SCALAR
                float gs[3];
                if (t.affine[0]) affine_step(t, a, uint32_t(q0 + l), t.dx, gs);
                add_rows_scalar(t, a, corner, fr, v, t.affine[0] ? gs : nullptr);
#else
                // A row's two faces, (w·v, w) each, are four adjacent floats: one 128-bit add.
                // The same products in the same order as add_rows_scalar, so the same bits.
                const hn::FixedTag<float, 4> d4;
                // Built in registers (scalar stores read back as a vector would stall).
                const auto W = hn::ConcatLowerLower(d4, hn::Set(d4, fr[0]), hn::Set(d4, 1 - fr[0]));
                const auto one = hn::Set(d4, 1.0f);
                const float wy[2] = {1 - fr[1], fr[1]}, wz[2] = {1 - fr[2], fr[2]};
                // The row strides in locals: a vector store may alias anything, so t's fields
                // would be read again after every one.
                const size_t ry = size_t(t.px[a]) * 2, rz = ry * size_t(t.py[a]);
                if (t.affine[0]) {
                    // APIC: each row's (lo, 1, hi, 1) values, affine_row_values' arithmetic.
                    float gs[3];
                    affine_step(t, a, uint32_t(q0 + l), t.dx, gs);
                    for (int dk = 0; dk < 2; ++dk)
                        for (int dj = 0; dj < 2; ++dj) {
                            float lo, hi;
                            affine_row_values(v, gs, fr, dj, dk, lo, hi);
                            const auto V = hn::InterleaveLower(d4, hn::InterleaveLower(d4, hn::Set(d4, lo), hn::Set(d4, hi)), one);
                            float* row = corner + size_t(dj) * ry + size_t(dk) * rz;
                            const auto w = hn::Mul(hn::Set(d4, wy[dj] * wz[dk]), W);
                            hn::StoreU(hn::Add(hn::LoadU(d4, row), hn::Mul(w, V)), d4, row);
                        }
                    continue;
                }
                const auto V = hn::InterleaveLower(d4, hn::Set(d4, v), one);
                for (int dk = 0; dk < 2; ++dk)
                    for (int dj = 0; dj < 2; ++dj) {
                        float* row = corner + size_t(dj) * ry + size_t(dk) * rz;
                        const auto w = hn::Mul(hn::Set(d4, wy[dj] * wz[dk]), W);
                        hn::StoreU(hn::Add(hn::LoadU(d4, row), hn::Mul(w, V)), d4, row);
                    }
#endif
            }
        }
    }
}

void CellsOf(const float* x, const float* y, const float* z, size_t begin, size_t end, const double origin[3],
             double dx, const int n[3], uint32_t* out) {
    const hn::ScalableTag<double> dd;
    const hn::Rebind<float, decltype(dd)> df;
    const hn::Rebind<int32_t, decltype(dd)> di;
    const size_t N = hn::Lanes(dd);
    const float* const pos[3] = {x, y, z};
    auto axis = [&](int a, size_t i) {
        auto v = hn::Floor(hn::Div(hn::Sub(hn::PromoteTo(dd, hn::LoadU(df, pos[a] + i)), hn::Set(dd, origin[a])),
                                   hn::Set(dd, dx)));
        v = hn::IfThenElse(hn::Eq(v, v), v, hn::Set(dd, -1.0));  // NaN: cell 0, as GridSpec::cell_of
        // DemoteTo saturates, so far outside the grid is clamped like cell_of does.
        return hn::Min(hn::Max(hn::DemoteTo(di, v), hn::Zero(di)), hn::Set(di, n[a] - 1));
    };
    size_t i = begin;
    for (; i + N <= end; i += N) {
        const auto c = hn::Add(axis(0, i), hn::Mul(hn::Set(di, n[0]), hn::Add(axis(1, i), hn::Mul(hn::Set(di, n[1]), axis(2, i)))));
        hn::StoreU(c, di, reinterpret_cast<int32_t*>(out + i));
    }
    for (; i < end; ++i) {  // GridSpec::cell_of
        int c[3];
        for (int a = 0; a < 3; ++a) {
            const double f = std::floor((double(pos[a][i]) - origin[a]) / dx);
            c[a] = !(f >= 0.0) ? 0 : (f >= double(n[a]) ? n[a] - 1 : int(f));
        }
        out[i] = uint32_t(c[0] + n[0] * (c[1] + n[1] * c[2]));
    }
}

/// Σ couplings · neighbours of one colour's cells at slots m.. of a colour-split row (links6 and
/// nb at slot m; nb in the other colour's array, whose slots m + p and m + p - 1 are the ±x
/// neighbours): off_diagonal()'s six terms in its order, couplings v or 0 by the link bits.
HWY_INLINE VF split_neighbour_sum(DF d, const uint8_t* links6, const float* nb, size_t p, size_t hy, size_t hz,
                                  VF v) {
    const DI di;
    const hn::Rebind<uint8_t, DI> d8;
    const VI l = hn::PromoteTo(di, hn::LoadU(d8, links6));
    auto cp = [&](int bit) {  // v where the link bit is set, else 0
        return hn::IfThenElseZero(hn::RebindMask(d, hn::Ne(hn::And(l, hn::Set(di, bit)), hn::Zero(di))), v);
    };
    VF s = hn::Mul(cp(1), hn::LoadU(d, nb + p));
    s = hn::Add(s, hn::Mul(cp(2), hn::LoadU(d, nb + p - 1)));
    s = hn::Add(s, hn::Mul(cp(4), hn::LoadU(d, nb + hy)));
    s = hn::Add(s, hn::Mul(cp(8), hn::LoadU(d, nb - hy)));
    s = hn::Add(s, hn::Mul(cp(16), hn::LoadU(d, nb + hz)));
    return hn::Add(s, hn::Mul(cp(32), hn::LoadU(d, nb - hz)));
}

int RbRowSplit(float* own, const float* other, const float* b, const float* inv, const uint8_t* links6, float v,
               size_t m0, size_t m1, size_t p, size_t hy, size_t hz) {
    const DF d;
    const size_t N = hn::Lanes(d);
    const VF vv = hn::Set(d, v);
    auto value = [&](size_t m) {
        const VF s = split_neighbour_sum(d, links6 + m, other + m, p, hy, hz, vv);
        return hn::Mul(hn::Sub(hn::LoadU(d, b + m), s), hn::LoadU(d, inv + m));
    };
    size_t m = m0;
    for (; m + N <= m1; m += N) hn::StoreU(value(m), d, own + m);
    // The last, partial vector: its loads past m1 read slots of this colour's read-only arrays
    // and of the other colour's x (the arrays are padded after each colour's slots: see
    // multigrid.cpp), and only its first lanes are stored, so no slot another task writes is
    // touched.
    if (m < m1 && N > 1) {
        hn::BlendedStore(value(m), hn::FirstN(d, m1 - m), d, own + m);
        m = m1;
    }
    return int(m);
}

void RbRowsSplit(const SplitSweep& s, size_t r0, size_t r1) {
    // RbRowSplit over consecutive rows in one call: at 64³ a row's colour is four AVX2
    // vectors, and a call per row cost as much as its sweep.
    const size_t hy = s.hx, hz = s.hx * size_t(s.ny);
    int j = int(r0 % size_t(s.ny)), k = int(r0 / size_t(s.ny));
    for (size_t r = r0; r < r1; ++r, ++j) {
        if (j == s.ny) {
            j = 0;
            ++k;
        }
        int i = s.row_begin[r];
        const int i1 = s.row_end[r];
        if (((i + j + k) & 1) != s.color) ++i;
        if (i >= i1) continue;
        const size_t rb = s.lead + r * s.hx, at = size_t(s.color) * s.half + rb;
        const size_t m0 = size_t(i >> 1), m1 = m0 + size_t(i1 - i + 1) / 2;
        RbRowSplit(s.x + at, s.x + size_t(1 - s.color) * s.half + rb, s.b + at, s.inv + at, s.links6 + at, s.v, m0, m1,
                   size_t(i & 1), hy, hz);
    }
}

int ResidualRowSplit(float* r, const SplitRows& e, const SplitRows& o, float v, size_t m0, size_t m1, size_t hy,
                     size_t hz) {
    const DF d;
    const size_t N = hn::Lanes(d);
    const VF vv = hn::Set(d, v);
    // b - (A_ii x + Σ couplings · neighbours) for the cells of one colour; p is their parity
    // along x.
    auto one = [&](const SplitRows& me, const float* other, size_t m, size_t p) {
        const VF s = split_neighbour_sum(d, me.links6 + m, other + m, p, hy, hz, vv);
        const VF ax = hn::Add(hn::Mul(hn::LoadU(d, me.diag + m), hn::LoadU(d, me.x + m)), s);
        return hn::Sub(hn::LoadU(d, me.b + m), ax);
    };
    size_t m = m0;
    for (; m + N <= m1; m += N)
        hn::StoreInterleaved2(one(e, o.x, m, 0), one(o, e.x, m, 1), d, r + 2 * m);
    // The last, partial vector: its loads past m1 read the next row's slots or the padding
    // (nothing writes them in this pass); only its first pairs are copied out.
    if (m < m1) {
        HWY_ALIGN float tmp[2 * HWY_MAX_BYTES / sizeof(float)];
        hn::StoreInterleaved2(one(e, o.x, m, 0), one(o, e.x, m, 1), d, tmp);
        std::copy(tmp, tmp + 2 * (m1 - m), r + 2 * m);
        m = m1;
    }
    return int(m);
}

int ProlongRowSplit(float* xe, float* xo, const uint8_t* le, const uint8_t* lo, const float* const crow[4],
                    const float wc[4], size_t m0, size_t m1) {
    const DF d;
    const DI di;
    const hn::Rebind<uint8_t, DI> d8;
    const size_t N = hn::Lanes(d);
    const VF quarter = hn::Set(d, 0.25f), three = hn::Set(d, 0.75f);
    const VI unknown = hn::Set(di, 64);
    // count < N: the last, partial vector. Its coarse and flag loads past m1 read the next
    // slots or row (read-only here; the levels are padded); the fine x past m1 may be another
    // task's row, so its lanes go through a buffer and only the first `count` are read and
    // written.
    auto add = [&](float* x, const uint8_t* l, size_t m, VF s, size_t count) {
        const auto mask = hn::RebindMask(d, hn::Ne(hn::And(hn::PromoteTo(di, hn::LoadU(d8, l + m)), unknown), hn::Zero(di)));
        if (count == N) {
            const VF old = hn::LoadU(d, x + m);
            hn::StoreU(hn::IfThenElse(mask, hn::Add(old, s), old), d, x + m);
            return;
        }
        HWY_ALIGN float buf[HWY_MAX_BYTES / sizeof(float)] = {};
        std::copy(x + m, x + m + count, buf);
        const VF old = hn::Load(d, buf);
        hn::Store(hn::IfThenElse(mask, hn::Add(old, s), old), d, buf);
        std::copy(buf, buf + count, x + m);
    };
    auto one = [&](size_t m, size_t count) {
        VF se = hn::Zero(d), so = hn::Zero(d);
        for (int q = 0; q < 4; ++q) {
            const VF w = hn::Set(d, wc[q]);
            const VF a = hn::LoadU(d, crow[q] + m - 1), b = hn::LoadU(d, crow[q] + m), c = hn::LoadU(d, crow[q] + m + 1);
            se = hn::Add(se, hn::Mul(w, hn::Add(hn::Mul(quarter, a), hn::Mul(three, b))));
            so = hn::Add(so, hn::Mul(w, hn::Add(hn::Mul(three, b), hn::Mul(quarter, c))));
        }
        add(xe, le, m, se, count);
        add(xo, lo, m, so, count);
    };
    size_t m = m0;
    for (; m + N <= m1; m += N) one(m, N);
    if (m < m1) {
        one(m, m1 - m);
        m = m1;
    }
    return int(m);
}

// The restriction's sum for one vector of coarse cells: Σ_q w[q]·(¼(f0 + f3) + ¾(f1 + f2)) over
// the 16 fine rows, f0..f3 each cell's four fine cells along x (load(q, f0, f1, f2, f3)). The
// scalar loop's products in its order, with no FMA.
template <class Load>
HWY_INLINE VF restrict_sum(DF d, const float w[16], Load&& load) {
    const VF quarter = hn::Set(d, 0.25f), three = hn::Set(d, 0.75f);
    VF s = hn::Zero(d);
    for (int q = 0; q < 16; ++q) {
        VF f0, f1, f2, f3;
        load(q, f0, f1, f2, f3);
        s = hn::Add(s, hn::Mul(hn::Set(d, w[q]), hn::Add(hn::Mul(quarter, hn::Add(f0, f3)), hn::Mul(three, hn::Add(f1, f2)))));
    }
    return s;
}

int RestrictRow(const float* const rows[16], const float w[16], size_t i0, size_t i1, const uint8_t* unknown,
                float* out) {
    const DF d;
    const DI di;
    const hn::Rebind<uint8_t, DI> d8;
    const size_t N = hn::Lanes(d);
    auto one = [&](size_t i) {
        // Coarse cell I reads fine 2I-1 .. 2I+2: the odd lanes of the pairs from 2I-2, both
        // lanes of those from 2I and the even lanes of those from 2I+2.
        const VF s = restrict_sum(d, w, [&](int q, VF& f0, VF& f1, VF& f2, VF& f3) {
            VF skip;
            hn::LoadInterleaved2(d, rows[q] + 2 * i - 2, skip, f0);
            hn::LoadInterleaved2(d, rows[q] + 2 * i, f1, f2);
            hn::LoadInterleaved2(d, rows[q] + 2 * i + 2, f3, skip);
        });
        const auto mask = hn::RebindMask(d, hn::Ne(hn::PromoteTo(di, hn::LoadU(d8, unknown + i)), hn::Zero(di)));
        hn::StoreU(hn::IfThenElseZero(mask, s), d, out + i);
    };
    if (i1 < i0 + N) return int(i0);
    size_t i = i0;
    for (; i + N <= i1; i += N) one(i);
    // The rest as one more vector ending at i1, over cells already done: an output depends
    // only on the fine residual, so the second write writes the same value.
    if (i < i1) one(i1 - N);
    return int(i1);
}

int RestrictRowSplit(const float* const rows[16], const float w[16], size_t m0, size_t m1, const uint8_t* le,
                     const uint8_t* lo, float* out_e, float* out_o) {
    const DF d;
    const DI di;
    const hn::Rebind<uint8_t, DI> d8;
    const size_t N = hn::Lanes(d);
    const VI unknown = hn::Set(di, 64);
    auto store = [&](const uint8_t* l, size_t m, VF s, float* out) {
        const auto mask = hn::RebindMask(d, hn::Ne(hn::And(hn::PromoteTo(di, hn::LoadU(d8, l + m)), unknown), hn::Zero(di)));
        hn::StoreU(hn::IfThenElseZero(mask, s), d, out + m);
    };
    auto one = [&](size_t m) {
        // The pair's even cell 2m reads fine 4m-1 .. 4m+2, its odd cell fine 4m+1 .. 4m+4.
        for (size_t par = 0; par < 2; ++par) {
            const VF s = restrict_sum(d, w, [&](int q, VF& f0, VF& f1, VF& f2, VF& f3) {
                hn::LoadInterleaved4(d, rows[q] + 4 * m + 2 * par - 1, f0, f1, f2, f3);
            });
            if (par == 0) store(le, m, s, out_e);
            else store(lo, m, s, out_o);
        }
    };
    if (m1 < m0 + N) return int(m0);
    size_t m = m0;
    for (; m + N <= m1; m += N) one(m);
    if (m < m1) one(m1 - N);  // as restrict_row
    return int(m1);
}

bool ExtrapolateRowKernel(const ExtrapolateRow& a, int i0, int i1, int gained[2]) {
    // Double lanes, as the scalar mean sums in double; flags and floats at the same lane count.
    const hn::ScalableTag<double> dd;
    const hn::Rebind<float, decltype(dd)> df;
    const hn::Rebind<int32_t, decltype(dd)> di;
    const hn::Rebind<uint8_t, decltype(dd)> d8;
    const int N = int(hn::Lanes(dd));
    if (i1 - i0 + 1 < N) return false;
    const auto zero = hn::Zero(di), one = hn::Set(di, 1);
    auto flags = [&](const uint8_t* p, int i) { return hn::Min(hn::PromoteTo(di, hn::LoadU(d8, p + i)), one); };
    int first = i1 + 1, last = i0 - 1;
    for (int i = i0; i <= i1; i += N) {
        const int s = std::min(i, i1 - N + 1);
        const auto o = flags(a.flag[0], s);
        const auto open = hn::Eq(o, zero);
        if (hn::AllFalse(di, open)) continue;  // inside the liquid: nothing to gain
        const decltype(o) f[6] = {flags(a.flag[0], s - 1), flags(a.flag[0], s + 1), flags(a.flag[1], s),
                                  flags(a.flag[2], s),     flags(a.flag[3], s),     flags(a.flag[4], s)};
        const auto any = hn::Or(hn::Or(hn::Or(f[0], f[1]), hn::Or(f[2], f[3])), hn::Or(f[4], f[5]));
        const auto cand = hn::And(open, hn::Ne(any, zero));
        if (hn::AllFalse(di, cand)) continue;
        const float* u[6] = {a.vel[0] + s - 1, a.vel[0] + s + 1, a.vel[1] + s, a.vel[2] + s, a.vel[3] + s, a.vel[4] + s};
        // The scalar sum skips an invalid neighbour; here it adds +0, which leaves a sum that
        // starts at +0 unchanged bit for bit.
        auto sum = hn::Zero(dd);
        for (int q = 0; q < 6; ++q) {
            const auto m = hn::RebindMask(df, hn::Ne(f[q], zero));
            sum = hn::Add(sum, hn::PromoteTo(dd, hn::IfThenElseZero(m, hn::LoadU(df, u[q]))));
        }
        const auto cnt = hn::Add(hn::Add(hn::Add(f[0], f[1]), hn::Add(f[2], f[3])), hn::Add(f[4], f[5]));
        const auto mean = hn::DemoteTo(df, hn::Div(sum, hn::PromoteTo(dd, cnt)));
        const auto cf = hn::RebindMask(df, cand);
        hn::StoreU(hn::IfThenElse(cf, mean, hn::LoadU(df, a.out + s)), df, a.out + s);
        hn::StoreU(hn::DemoteTo(d8, hn::Or(o, hn::IfThenElseZero(cand, one))), d8, a.out_flag + s);
        uint8_t bits[8] = {};  // a vector of doubles has at most 8 lanes per 512 bits
        hn::StoreMaskBits(di, cand, bits);
        uint64_t b = 0;
        std::memcpy(&b, bits, sizeof b);
        first = std::min(first, s + std::countr_zero(b));
        last = std::max(last, s + int(std::bit_width(b)) - 1);
    }
    gained[0] = first;
    gained[1] = last;
    return true;
}

}  // namespace HWY_NAMESPACE
}  // namespace flipsim::simd
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace flipsim::simd {
HWY_EXPORT(G2PAdvect);
HWY_EXPORT(SampleMac);
HWY_EXPORT(KernelSum);
HWY_EXPORT(P2GScatter);
HWY_EXPORT(KernelSumsAt);
HWY_EXPORT(AdvectSurfaceRow);
size_t advect_surface_row(const G2PArgs& a, const float* phi, const int n[3], int j, int k, float skip, bool inside, float* out) {
    return HWY_DYNAMIC_DISPATCH(AdvectSurfaceRow)(a, phi, n, j, k, skip, inside, out);
}
void kernel_sums_at(const float* ex, const float* ey, const float* ez, size_t n, const float* o, int nv,
                    float inv_R2, float* out) {
    HWY_DYNAMIC_DISPATCH(KernelSumsAt)(ex, ey, ez, n, o, nv, inv_R2, out);
}

HWY_EXPORT(KernelMomentsAt);
void kernel_moments_at(const float* ex, const float* ey, const float* ez, size_t n, float inv_R2, float* out) {
    HWY_DYNAMIC_DISPATCH(KernelMomentsAt)(ex, ey, ez, n, inv_R2, out);
}

void p2g_scatter(const P2GTile& t, uint32_t begin, uint32_t end) { HWY_DYNAMIC_DISPATCH(P2GScatter)(t, begin, end); }

HWY_EXPORT(CellsOf);
HWY_EXPORT(ExtrapolateRowKernel);
bool extrapolate_row(const ExtrapolateRow& r, int i0, int i1, int gained[2]) {
    return HWY_DYNAMIC_DISPATCH(ExtrapolateRowKernel)(r, i0, i1, gained);
}
HWY_EXPORT(ResidualRowSplit);
HWY_EXPORT(ProlongRowSplit);
HWY_EXPORT(RbRowsSplit);
void rb_rows_split(const SplitSweep& s, size_t r0, size_t r1) { HWY_DYNAMIC_DISPATCH(RbRowsSplit)(s, r0, r1); }
HWY_EXPORT(RestrictRow);
HWY_EXPORT(RestrictRowSplit);
int restrict_row(const float* const rows[16], const float w[16], size_t i0, size_t i1, const uint8_t* unknown,
                 float* out) {
    return HWY_DYNAMIC_DISPATCH(RestrictRow)(rows, w, i0, i1, unknown, out);
}
int restrict_row_split(const float* const rows[16], const float w[16], size_t m0, size_t m1, const uint8_t* le,
                       const uint8_t* lo, float* out_e, float* out_o) {
    return HWY_DYNAMIC_DISPATCH(RestrictRowSplit)(rows, w, m0, m1, le, lo, out_e, out_o);
}

int residual_row_split(float* r, const SplitRows& e, const SplitRows& o, float v, size_t m0, size_t m1, size_t hy,
                       size_t hz) {
    return HWY_DYNAMIC_DISPATCH(ResidualRowSplit)(r, e, o, v, m0, m1, hy, hz);
}
int prolong_row_split(float* xe, float* xo, const uint8_t* le, const uint8_t* lo, const float* const crow[4],
                      const float wc[4], size_t m0, size_t m1) {
    return HWY_DYNAMIC_DISPATCH(ProlongRowSplit)(xe, xo, le, lo, crow, wc, m0, m1);
}

void cells_of(const float* x, const float* y, const float* z, size_t begin, size_t end, const double origin[3],
              double dx, const int n[3], uint32_t* out) {
    HWY_DYNAMIC_DISPATCH(CellsOf)(x, y, z, begin, end, origin, dx, n, out);
}


void g2p_advect(const G2PArgs& a, size_t begin, size_t end) { HWY_DYNAMIC_DISPATCH(G2PAdvect)(a, begin, end); }
void sample_mac(const G2PArgs& a, size_t begin, size_t end, float* const out[3]) {
    HWY_DYNAMIC_DISPATCH(SampleMac)(a, begin, end, out);
}

void kernel_sum(const float* px, const float* py, const float* pz, size_t count, const uint32_t* spans, int nspans,
                const double x[3], double R2, double inv_R2, double out[4]) {
    HWY_DYNAMIC_DISPATCH(KernelSum)(px, py, pz, count, spans, nspans, x, R2, inv_R2, out);
}
}  // namespace flipsim::simd
#endif

#include "flipsim/stages/extrapolate.h"

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstring>
#include <vector>

#include "flipsim/core/parallel.h"
#include "flipsim/simd/simd.h"
#if FLIPSIM_HAVE_HWY
#include "flipsim/simd/particle_kernels.h"
#endif

namespace flipsim {

namespace {

/// body(j, k) for the rows (j, k) with (j + k) % 2 == parity. No two of them are neighbours
/// along y or z, so a pass over them may write its own rows while it reads the others'.
template <class F>
void parallel_rows_of_parity(int ny, int nz, int parity, F&& body) {
    // 32 rows a task: most rows cost little (one span test), and a task's set-up as much.
    const int half = (ny + 1) / 2;
    parallel_chunks(size_t(half) * size_t(nz), 32, [&](size_t b, size_t e) {
        for (size_t r = b; r < e; ++r) {
            const int k = int(r / size_t(half)), j = 2 * int(r % size_t(half)) + ((k + parity) & 1);
            if (j < ny) body(j, k);
        }
    });
}

uint64_t word(const uint8_t* q) {
    uint64_t w;
    std::memcpy(&w, q, sizeof w);
    return w;
}

/// Per row of one component: where the next layer's candidates may lie (the valid span before
/// the first layer, then the span of the faces the last layer gained: a face that is still not
/// valid after a layer has no neighbour that was valid before it), and the same for the layer
/// being computed; a row of zeros.
struct RowSpans {
    std::vector<int32_t> first, last, first_next, last_next;
    std::vector<uint8_t> zeros;
};

/// extrapolate_velocity for component a, its face array u, flags fl and snapshot old.
void extrapolate_component(int a, int layers, const GridSpec& g, Array3<uint8_t>& fl, Array3<float>& u,
                           Array3<uint8_t>& old, RowSpans& spans, [[maybe_unused]] bool vectorized,
                           bool linear_first_layer) {
    std::vector<int32_t>& first = spans.first;
    std::vector<int32_t>& last = spans.last;
    std::vector<int32_t>& first_next = spans.first_next;
    std::vector<int32_t>& last_next = spans.last_next;
    std::vector<uint8_t>& zeros = spans.zeros;
    const Index3 s = g.face_size(a);
    const size_t rows = size_t(s.y) * size_t(s.z), nx = size_t(s.x);
    for (auto* v : {&first, &last, &first_next, &last_next}) v->resize(rows);
    zeros.assign(nx, 0);
    // The snapshot of the flags each layer reads (a layer reads only the previous layer's
    // values): all of them first, then only the rows the last layer changed.
    if (old.size() != s) old.resize(s);
    parallel_chunks(fl.count(), 1 << 16, [&](size_t b, size_t e) {
        std::copy(fl.data() + b, fl.data() + e, old.data() + b);
    });
    parallel_for_each(rows, [&](size_t row) {
        const uint8_t* f = &old[row * nx];
        // Eight flags at a time over the empty stretches at the row's ends.
        int b = 0, e = s.x - 1;
        while (b + 8 <= s.x && !word(f + b)) b += 8;
        while (b < s.x && !f[b]) ++b;
        while (e >= 7 && !word(f + e - 7)) e -= 8;
        while (e >= 0 && !f[e]) --e;
        first[row] = b;  // b > e: none in the row
        last[row] = e;
    }, 256);
    for (int layer = 0; layer < layers; ++layer) {
        // The snapshot of a row changes only where the last layer gained faces.
        if (layer > 0)
            parallel_for_each(rows, [&](size_t row) {
                if (first[row] <= last[row])
                    std::copy(&fl[row * nx] + first[row], &fl[row * nx] + last[row] + 1, &old[row * nx] + first[row]);
            }, 256);
        const bool linear = layer == 0 && linear_first_layer;
        // In two halves, so that no row is written while a neighbour reads it: the kernel
        // loads whole vectors of the rows beside it, valid lanes or not.
        for (int parity = 0; parity < 2; ++parity)
        parallel_rows_of_parity(s.y, s.z, parity, [&](int j, int k) {
            const size_t row = size_t(j) + size_t(s.y) * size_t(k);
            // Candidates lie within one face of the spans of this row and the four beside it.
            int lo = s.x, hi = -1;
            auto widen = [&](int jj, int kk) {
                if (jj < 0 || jj >= s.y || kk < 0 || kk >= s.z) return;
                const size_t r = size_t(jj) + size_t(s.y) * size_t(kk);
                if (first[r] > last[r]) return;
                lo = std::min(lo, first[r] - 1);
                hi = std::max(hi, last[r] + 1);
            };
            widen(j, k); widen(j - 1, k); widen(j + 1, k); widen(j, k - 1); widen(j, k + 1);
            lo = std::max(lo, 0);
            hi = std::min(hi, s.x - 1);
            int gained_first = s.x, gained_last = -1;
            if (lo <= hi) {
                // Rows beside this one (a row of zeros outside the grid).
                const uint8_t* o = &old(0, j, k);
                const uint8_t* ym = j > 0 ? &old(0, j - 1, k) : zeros.data();
                const uint8_t* yp = j + 1 < s.y ? &old(0, j + 1, k) : zeros.data();
                const uint8_t* zm = k > 0 ? &old(0, j, k - 1) : zeros.data();
                const uint8_t* zp = k + 1 < s.z ? &old(0, j, k + 1) : zeros.data();
                float* uo = &u(0, j, k);
                const float* uym = j > 0 ? &u(0, j - 1, k) : uo;
                const float* uyp = j + 1 < s.y ? &u(0, j + 1, k) : uo;
                const float* uzm = k > 0 ? &u(0, j, k - 1) : uo;
                const float* uzp = k + 1 < s.z ? &u(0, j, k + 1) : uo;
                uint8_t* fn = &fl(0, j, k);
                // Face i gains a value: the mean of its valid neighbours, in a fixed order
                // (-x, +x, -y, +y, -z, +z).
                auto one = [&](int i) {
                    if (o[i]) return;
                    const uint8_t l = i > 0 ? o[i - 1] : 0, r = i + 1 < s.x ? o[i + 1] : 0;
                    if (!(l | r | ym[i] | yp[i] | zm[i] | zp[i])) return;
                    double sum = 0;
                    int cnt = 0;
                    if (linear) {
                        // Each valid neighbour n1 = f + e, and 2u(n1) - u(f + 2e) where that
                        // face is valid too (flags of the layer's snapshot, like n1's).
                        auto along = [&](int di, int dj, int dk) {
                            const int i1 = i + di, j1 = j + dj, k1 = k + dk;
                            if (i1 < 0 || i1 >= s.x || j1 < 0 || j1 >= s.y || k1 < 0 || k1 >= s.z) return;
                            if (!old(i1, j1, k1)) return;
                            const int i2 = i1 + di, j2 = j1 + dj, k2 = k1 + dk;
                            const bool two = i2 >= 0 && i2 < s.x && j2 >= 0 && j2 < s.y && k2 >= 0 && k2 < s.z && old(i2, j2, k2);
                            sum += two ? 2.0 * double(u(i1, j1, k1)) - double(u(i2, j2, k2)) : double(u(i1, j1, k1));
                            ++cnt;
                        };
                        along(-1, 0, 0); along(1, 0, 0); along(0, -1, 0); along(0, 1, 0); along(0, 0, -1); along(0, 0, 1);
                    } else {
                        if (l) { sum += uo[i - 1]; ++cnt; }
                        if (r) { sum += uo[i + 1]; ++cnt; }
                        if (ym[i]) { sum += uym[i]; ++cnt; }
                        if (yp[i]) { sum += uyp[i]; ++cnt; }
                        if (zm[i]) { sum += uzm[i]; ++cnt; }
                        if (zp[i]) { sum += uzp[i]; ++cnt; }
                    }
                    uo[i] = float(sum / cnt);
                    fn[i] = 1;
                    gained_first = std::min(gained_first, i);
                    gained_last = i;
                };
                int i = lo;
#if FLIPSIM_HAVE_HWY
                if (vectorized && !linear) {
                    // The row's ends take the scalar test (a neighbour along x is missing).
                    if (i == 0) one(i++);
                    const int end = std::min(hi, s.x - 2);
                    const simd::ExtrapolateRow args{{o, ym, yp, zm, zp}, {uo, uym, uyp, uzm, uzp}, uo, fn};
                    int got[2];
                    if (i <= end && simd::extrapolate_row(args, i, end, got)) {
                        gained_first = std::min(gained_first, got[0]);
                        gained_last = std::max(gained_last, got[1]);
                        i = end + 1;
                    }
                }
#endif
                for (; i <= hi; ++i) {
                    // Eight faces at a time while no face of them can gain a value: flags
                    // are 0 or 1, so ~flag & (any neighbour's flag) is non-zero exactly at
                    // a candidate byte.
                    while (i >= 1 && i + 8 < s.x && i + 7 <= hi) {
                        const uint64_t nb = word(o + i - 1) | word(o + i + 1) | word(ym + i) | word(yp + i) |
                                            word(zm + i) | word(zp + i);
                        if (~word(o + i) & nb) break;
                        i += 8;
                    }
                    if (i > hi) break;
                    one(i);
                }
            }
            first_next[row] = gained_first;
            last_next[row] = gained_last;
        });
        std::swap(first, first_next);
        std::swap(last, last_next);
    }
    // Faces no layer reached are far from the liquid; zero them so no stale value survives.
    parallel_chunks(u.count(), 16384, [&](size_t b, size_t e) {
        float* uu = u.data();
        const uint8_t* ff = fl.data();
        for (size_t f = b; f < e; ++f) uu[f] = ff[f] ? uu[f] : 0.0f;
    });
}

}  // namespace

void extrapolate_velocity(int layers, const GridSpec& g, FaceFlags& valid, MacVelocity& vel, FaceFlags& old,
                          bool linear_first_layer) {
    // Each component's row spans, kept between calls (per calling thread) so a substep
    // allocates nothing here; bound here, in the calling thread, as the tasks below may run on
    // any thread.
    static thread_local std::array<RowSpans, 3> tl_spans;
    std::array<RowSpans, 3>& spans = tl_spans;
    bool vectorized = false;
#if FLIPSIM_HAVE_HWY
    vectorized = simd_enabled();
#endif
    // A layer's loops are short (at 64³ a call is some 90 of 10–70 µs): as TBB loops one
    // component at a time they mostly waited for each other (2.17 ms on 2 threads, 2.29 on 1).
    // The components as three concurrent tasks took 1.63 ms; one team for the whole call
    // (with_team), its loops one after another, 1.15–1.16 against those tasks' 1.20 ms.
    with_team([&] {
        for (int c = 0; c < 3; ++c)
            extrapolate_component(c, layers, g, valid[c], vel[c], old[c], spans[size_t(c)], vectorized, linear_first_layer);
    });
}

void mark_fluid_faces(const CellLabels& labels, const FaceWeights& weights, const GridSpec& g,
                      FaceFlags& valid) {
    if (valid.u.size() != g.face_size(0)) valid.resize(g);
    for (int a = 0; a < 3; ++a) {
        const Index3 s = g.face_size(a);
        parallel_rows(s.y, s.z, [&](int j, int k) {
            const float* w = &weights[a](0, j, k);
            uint8_t* out = &valid[a](0, j, k);
            if (a == 0) {
                // Faces i of the row: the cells i - 1 and i of the same row.
                const uint8_t* L = &labels(0, j, k);
                const int n = g.n.x;
                for (int i = 0; i < s.x; ++i) {
                    const bool below = i > 0 && L[i - 1] == kFluid, above = i < n && L[i] == kFluid;
                    out[i] = uint8_t(w[i] <= 0.0f || below || above);
                }
                return;
            }
            // Along y or z: the rows of cells below and above the row of faces (none outside).
            const int jb = a == 1 ? j - 1 : j, kb = a == 2 ? k - 1 : k;
            const bool has_below = (a == 1 ? jb : kb) >= 0, has_above = (a == 1 ? j : k) < g.n[a];
            const uint8_t* Lb = has_below ? &labels(0, jb, kb) : nullptr;
            const uint8_t* La = has_above ? &labels(0, j, k) : nullptr;
            for (int i = 0; i < s.x; ++i) {
                const bool below = Lb && Lb[i] == kFluid, above = La && La[i] == kFluid;
                out[i] = uint8_t(w[i] <= 0.0f || below || above);
            }
        });
    }
}

}  // namespace flipsim

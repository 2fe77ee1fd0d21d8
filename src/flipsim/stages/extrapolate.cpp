#include "flipsim/stages/extrapolate.h"

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <vector>

#include "flipsim/core/parallel.h"

namespace flipsim {

void extrapolate_velocity(int layers, const GridSpec& g, FaceFlags& valid, MacVelocity& vel,
                          Array3<uint8_t>& old, bool linear_first_layer) {
    // Per row of the previous layer's flags: the valid span; and a row of zeros. Kept between
    // calls (per calling thread) so a substep allocates nothing here.
    // (References bound here, in the calling thread: the parallel bodies below must use this
    // thread's vectors, not their own thread-local ones.)
    static thread_local std::vector<int32_t> tl_first, tl_last;
    static thread_local std::vector<uint8_t> tl_zeros;
    std::vector<int32_t>& first = tl_first;
    std::vector<int32_t>& last = tl_last;
    std::vector<uint8_t>& zeros = tl_zeros;
    for (int a = 0; a < 3; ++a) {
        const Index3 s = g.face_size(a);
        Array3<float>& u = vel[a];
        Array3<uint8_t>& fl = valid[a];
        const size_t rows = size_t(s.y) * size_t(s.z);
        first.resize(rows);
        last.resize(rows);
        zeros.assign(size_t(s.x), 0);
        for (int layer = 0; layer < layers; ++layer) {
            // Snapshot of the flags (the layer reads only the previous layer's values).
            if (old.size() != s) old.resize(s);
            parallel_chunks(fl.count(), 1 << 16, [&](size_t b, size_t e) {
                std::copy(fl.data() + b, fl.data() + e, old.data() + b);
            });
            parallel_for_each(rows, [&](size_t row) {
                const uint8_t* f = &old[row * size_t(s.x)];
                int b = 0, e = s.x - 1;
                while (b < s.x && !f[b]) ++b;
                while (e >= 0 && !f[e]) --e;
                first[row] = b;  // b > e: no valid face in the row
                last[row] = e;
            }, 256);
            parallel_rows(s.y, s.z, [&](int j, int k) {
                // A face can gain a value only next to a valid one: scan just past the valid
                // spans of this row and of the four rows beside it.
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
                // Rows beside this one (a row of zeros outside the grid).
                const uint8_t* o = &old(0, j, k);
                const uint8_t* ym = j > 0 ? &old(0, j - 1, k) : zeros.data();
                const uint8_t* yp = j + 1 < s.y ? &old(0, j + 1, k) : zeros.data();
                const uint8_t* zm = k > 0 ? &old(0, j, k - 1) : zeros.data();
                const uint8_t* zp = k + 1 < s.z ? &old(0, j, k + 1) : zeros.data();
                const float* uo = &u(0, j, k);
                const float* uym = j > 0 ? &u(0, j - 1, k) : nullptr;
                const float* uyp = j + 1 < s.y ? &u(0, j + 1, k) : nullptr;
                const float* uzm = k > 0 ? &u(0, j, k - 1) : nullptr;
                const float* uzp = k + 1 < s.z ? &u(0, j, k + 1) : nullptr;
                float* un = &u(0, j, k);
                uint8_t* fn = &fl(0, j, k);
                auto word = [](const uint8_t* q) {
                    uint64_t w;
                    std::memcpy(&w, q, sizeof w);
                    return w;
                };
                for (int i = lo; i <= hi; ++i) {
                    // Eight faces at a time while no face of them can gain a value: flags are
                    // 0 or 1, so ~flag & (any neighbour's flag) is non-zero exactly at a
                    // candidate byte.
                    while (i >= 1 && i + 8 < s.x && i + 7 <= hi) {
                        const uint64_t nb = word(o + i - 1) | word(o + i + 1) | word(ym + i) | word(yp + i) |
                                            word(zm + i) | word(zp + i);
                        if (~word(o + i) & nb) break;
                        i += 8;
                    }
                    if (i > hi) break;
                    if (o[i]) continue;
                    const uint8_t l = i > 0 ? o[i - 1] : 0, r = i + 1 < s.x ? o[i + 1] : 0;
                    if (!(l | r | ym[i] | yp[i] | zm[i] | zp[i])) continue;
                    // The mean of the valid neighbours, in a fixed order (-x, +x, -y, +y, -z, +z).
                    double sum = 0;
                    int cnt = 0;
                    if (layer == 0 && linear_first_layer) {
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
                        un[i] = float(sum / cnt);
                        fn[i] = 1;
                        continue;
                    }
                    if (l) { sum += uo[i - 1]; ++cnt; }
                    if (r) { sum += uo[i + 1]; ++cnt; }
                    if (ym[i]) { sum += uym[i]; ++cnt; }
                    if (yp[i]) { sum += uyp[i]; ++cnt; }
                    if (zm[i]) { sum += uzm[i]; ++cnt; }
                    if (zp[i]) { sum += uzp[i]; ++cnt; }
                    un[i] = float(sum / cnt);
                    fn[i] = 1;
                }
            });
        }
        // Faces no layer reached are far from the liquid; zero them so no stale value survives.
        parallel_for_each(u.count(), [&](size_t f) { if (!fl[f]) u[f] = 0.0f; }, 16384);
    }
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

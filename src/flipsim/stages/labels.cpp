#include "flipsim/stages/labels.h"

#include <algorithm>

#include "flipsim/core/parallel.h"

namespace flipsim {

bool at_liquid_surface(const CellLabels& labels, int i, int j, int k) {
    const bool fluid = labels(i, j, k) == kFluid;
    for (int dk = -1; dk <= 1; ++dk)
        for (int dj = -1; dj <= 1; ++dj)
            for (int di = -1; di <= 1; ++di) {
                const int a = i + di, b = j + dj, c = k + dk;
                if (labels.in_bounds(a, b, c) && (labels(a, b, c) == kFluid) != fluid) return true;
            }
    return false;
}

void liquid_surface_row(const CellLabels& labels, int j, int k, uint8_t* band) {
    const Index3 n = labels.size();
    // Per i: whether the 3x3 rows around (j, k) hold a FLUID cell and a non-FLUID cell there;
    // then the same over i - 1 … i + 1.
    constexpr int kMax = 4096;
    uint8_t col_fluid[kMax], col_other[kMax];
    if (n.x > kMax) {
        for (int i = 0; i < n.x; ++i) band[i] = at_liquid_surface(labels, i, j, k);
        return;
    }
    for (int i = 0; i < n.x; ++i) col_fluid[i] = col_other[i] = 0;
    for (int c = std::max(k - 1, 0); c <= std::min(k + 1, n.z - 1); ++c)
        for (int b = std::max(j - 1, 0); b <= std::min(j + 1, n.y - 1); ++b) {
            const uint8_t* row = &labels(0, b, c);
            for (int i = 0; i < n.x; ++i) {
                const uint8_t f = row[i] == kFluid;
                col_fluid[i] |= f;
                col_other[i] |= uint8_t(f ^ 1);
            }
        }
    const uint8_t* me = &labels(0, j, k);
    for (int i = 0; i < n.x; ++i) {
        const int lo = std::max(i - 1, 0), hi = std::min(i + 1, n.x - 1);
        uint8_t f = 0, o = 0;
        for (int a = lo; a <= hi; ++a) { f |= col_fluid[a]; o |= col_other[a]; }
        band[i] = me[i] == kFluid ? o : f;
    }
}

void liquid_face_band_row(const CellLabels& labels, int j, int k, uint8_t* band) {
    const Index3 n = labels.size();
    const uint8_t* me = &labels(0, j, k);
    const uint8_t* nb[4] = {j > 0 ? &labels(0, j - 1, k) : nullptr, j + 1 < n.y ? &labels(0, j + 1, k) : nullptr,
                            k > 0 ? &labels(0, j, k - 1) : nullptr, k + 1 < n.z ? &labels(0, j, k + 1) : nullptr};
    for (int i = 0; i < n.x; ++i) {
        const bool f = me[i] == kFluid;
        bool diff = (i > 0 && (me[i - 1] == kFluid) != f) || (i + 1 < n.x && (me[i + 1] == kFluid) != f);
        for (const uint8_t* r : nb)
            if (r && (r[i] == kFluid) != f) diff = true;
        band[i] = diff;
    }
}

void label_cells(const ParticleBins& bins, const GridSpec& g, CellLabels& labels,
                 Array3<float>* fill, int ppc, const Array3<float>* open) {
    if (labels.size() != g.n) labels.resize(g.n);
    if (fill && fill->size() != g.n) fill->resize(g.n);
    const float inv = 1.0f / float(ppc);
    parallel_for_each(g.cell_count(), [&](size_t c) {
        const uint32_t n = bins.count(c);
        const float vol = open ? (*open)[c] : 1.0f;
        labels[c] = n > 0 ? kFluid : (vol <= 0.0f ? kSolid : kAir);
        // A full cell that is part solid holds proportionally fewer particles.
        if (fill) (*fill)[c] = vol >= 1.0f ? float(n) * inv : float(n) * inv / std::max(vol, 0.05f);
    }, 16384);
}

}  // namespace flipsim

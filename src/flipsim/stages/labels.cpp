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
    if (n.x == 0) return;
    const uint8_t* me = &labels(0, j, k);
    // A missing row beside the grid's side reads as the row itself (it then differs nowhere),
    // so the loop has no branch and the compiler vectorizes it; the row's two end cells, which
    // lack a neighbour along x, are done apart.
    const uint8_t* nb[4] = {j > 0 ? &labels(0, j - 1, k) : me, j + 1 < n.y ? &labels(0, j + 1, k) : me,
                            k > 0 ? &labels(0, j, k - 1) : me, k + 1 < n.z ? &labels(0, j, k + 1) : me};
    const uint8_t *ym = nb[0], *yp = nb[1], *zm = nb[2], *zp = nb[3];
    auto fluid = [](uint8_t l) { return uint8_t(l == kFluid); };
    auto end_cell = [&](int i) {
        const uint8_t f = fluid(me[i]);
        uint8_t d = uint8_t((fluid(ym[i]) ^ f) | (fluid(yp[i]) ^ f) | (fluid(zm[i]) ^ f) | (fluid(zp[i]) ^ f));
        if (i > 0) d |= fluid(me[i - 1]) ^ f;
        if (i + 1 < n.x) d |= fluid(me[i + 1]) ^ f;
        band[i] = d;
    };
    end_cell(0);
    for (int i = 1; i + 1 < n.x; ++i) {
        const uint8_t f = fluid(me[i]);
        band[i] = uint8_t((fluid(me[i - 1]) ^ f) | (fluid(me[i + 1]) ^ f) | (fluid(ym[i]) ^ f) | (fluid(yp[i]) ^ f) |
                          (fluid(zm[i]) ^ f) | (fluid(zp[i]) ^ f));
    }
    if (n.x > 1) end_cell(n.x - 1);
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

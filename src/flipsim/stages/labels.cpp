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

#include "flipsim/stages/labels.h"

#include "flipsim/core/parallel.h"

namespace flipsim {

void label_cells(const ParticleBins& bins, const GridSpec& g, CellLabels& labels,
                 Array3<float>* fill, int ppc) {
    if (labels.size() != g.n) labels.resize(g.n);
    if (fill && fill->size() != g.n) fill->resize(g.n);
    const float inv = 1.0f / float(ppc);
    parallel_for_each(g.cell_count(), [&](size_t c) {
        const uint32_t n = bins.count(c);
        labels[c] = n > 0 ? kFluid : kAir;
        if (fill) (*fill)[c] = float(n) * inv;
    }, 16384);
}

}  // namespace flipsim

#include "flipsim/stages/labels.h"

#include "flipsim/core/parallel.h"

namespace flipsim {

void label_cells(const ParticleBins& bins, const GridSpec& g, CellLabels& labels) {
    if (labels.size() != g.n) labels.resize(g.n);
    parallel_for_each(g.cell_count(), [&](size_t c) {
        labels[c] = bins.count(c) > 0 ? kFluid : kAir;
    }, 16384);
}

}  // namespace flipsim

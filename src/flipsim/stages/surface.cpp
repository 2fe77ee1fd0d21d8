#include "flipsim/stages/surface.h"

#include <algorithm>
#include <cmath>

#include "flipsim/core/parallel.h"
#include "flipsim/grid/axis_pass.h"
#include "flipsim/grid/operators.h"
#include "flipsim/grid/sample.h"
#include "flipsim/simd/simd.h"
#include "flipsim/stages/level_set.h"
#if FLIPSIM_HAVE_HWY
#include "flipsim/simd/particle_kernels.h"
#endif

namespace flipsim {

void source_surface_phi(const std::vector<LiquidSource>& sources, const GridSpec& g, Array3<float>& phi) {
    if (phi.size() != g.n) phi.resize(g.n);
    const double far = kFar * g.dx;
    // A box side on or beyond a domain wall is no liquid surface (the wall holds the liquid
    // there): move it out of reach, or a tank's cells beside the walls would read the wall as
    // their nearest surface.
    std::vector<Shape> shapes;
    for (const LiquidSource& s : sources) {
        Shape sh = s.shape;
        if (sh.kind == ShapeKind::Box && !sh.rotated) {
            const Vec3d lo = g.origin, hi = g.max_corner();
            for (int a = 0; a < 3; ++a) {
                if (sh.min[a] <= lo[a]) sh.min[a] = lo[a] - 2 * far;
                if (sh.max[a] >= hi[a]) sh.max[a] = hi[a] + 2 * far;
            }
            sh.center = (sh.min + sh.max) * 0.5;
        }
        shapes.push_back(sh);
    }
    parallel_rows(g.n.y, g.n.z, [&](int j, int k) {
        for (int i = 0; i < g.n.x; ++i) {
            const Vec3d x = g.cell_center(i, j, k);
            double d = far;
            for (const Shape& s : shapes) d = std::min(d, s.sdf(x));
            phi(i, j, k) = float(std::clamp(d, -far, far));
        }
    });
    if (shapes.size() < 2) return;
    // Inside a union the minimum of the shapes' distances is too shallow where two shapes touch
    // or overlap: on a face they share it is 0, a surface inside the liquid (in the VDBs'
    // surface_tracked, to the pressure's labels of a cell centred on it, and to the narrow band,
    // which kept particles all along it). A cell centre k cells (chessboard) from the nearest
    // centre outside every shape is at least (k - √3/2)·dx deep, so the depth is that at least;
    // near the real surface the minimum is deeper and stays.
    Array3<uint8_t> reach(g.n), grown(g.n);
    for (size_t c = 0; c < g.cell_count(); ++c) reach[c] = phi[c] >= 0.0f;
    Array3<float> bound(g.n, -float(far));
    for (int r = 1; r <= int(kFar) + 1; ++r) {
        dilate_chessboard(reach, 1, grown, reach);  // within r cells of a centre outside
        for (size_t c = 0; c < g.cell_count(); ++c)
            if (phi[c] < 0.0f && grown[c] && bound[c] == -float(far))
                bound[c] = -float(std::min(far, (r - 0.8660254037844386) * g.dx));
        reach.swap(grown);
    }
    for (size_t c = 0; c < g.cell_count(); ++c)
        if (phi[c] < 0.0f) phi[c] = std::min(phi[c], bound[c]);
}

void advect_surface_phi(const Array3<float>& phi, const MacVelocity& vel, double dt, const GridSpec& g,
                        Array3<float>& out, bool inside) {
    if (out.size() != g.n) out.resize(g.n);
    const float skip = float((kFar - 1.0) * g.dx);
    const Lattice cells = cell_lattice();
#if FLIPSIM_HAVE_HWY
    // Vectorized along the rows (float; the scalar reference below is double).
    const bool vec = simd_enabled();
    simd::G2PArgs a;
    simd::set_velocity(a, vel, g, dt);
    const int n[3] = {g.n.x, g.n.y, g.n.z};
#endif
    parallel_rows(g.n.y, g.n.z, [&](int j, int k) {
        int i0 = 0;
#if FLIPSIM_HAVE_HWY
        if (vec) i0 = int(simd::advect_surface_row(a, phi.data(), n, j, k, skip, inside, out.data()));
#endif
        for (int i = i0; i < g.n.x; ++i) {
            const float v = phi(i, j, k);
            if ((inside ? v : std::abs(v)) >= skip) { out(i, j, k) = v; continue; }
            const Vec3d x = g.cell_center(i, j, k);
            // The trilinear velocity at a cell centre is the mean of the cell's two faces along
            // each axis (the other axes' weights are 0 and 1): no stencil to build.
            const Vec3d uc(0.5 * (double(vel.u(i, j, k)) + double(vel.u(i + 1, j, k))),
                           0.5 * (double(vel.v(i, j, k)) + double(vel.v(i, j + 1, k))),
                           0.5 * (double(vel.w(i, j, k)) + double(vel.w(i, j, k + 1))));
            const Vec3d mid = x - uc * (0.5 * dt);
            const Vec3d back = x - sample_velocity(vel, g, mid) * dt;
            out(i, j, k) = float(sample(phi, g, cells, back));
        }
    });
}

size_t constrain_surface_to_particles(const Array3<float>& pphi, double tol_cells, double depth,
                                      const GridSpec& g, Array3<float>& phi, const Array3<float>* solid_phi,
                                      double solid_reach, bool seeded) {
    if (phi.size() != g.n) {  // nothing tracked yet: start from the particles
        phi = pphi;
        return 0;
    }
    const float tau = float(tol_cells * g.dx), far = float(kFar * g.dx);
    const float tau_solid = tau + float(g.dx);
    // Off the particle level set's band φ_p is only ∓kFar·dx: there the particles say just
    // which side the cell is on (a cell whose whole neighbourhood is full is liquid), so only
    // the sign is held.
    const float margin = float(depth);
    return size_t(parallel_sum(g.cell_count(), [&](size_t c) {
        const float p = pphi[c], v = phi[c];
        float w;
        if (p <= -far) w = std::clamp(v, -far, -margin);
        else if (p >= far) w = std::clamp(v, margin, far);
        else if (solid_phi && (*solid_phi)[c] < solid_reach)
            // Freshly seeded, the particles keep off the solids (seeding fills the open samples
            // only), so beside a submerged solid φ_p reads a surface that is not there. The
            // first constraint, which the volume targets are measured after, keeps a deep tracked
            // value there while they say liquid; later ones reset it as before until the
            // particles fill in. (Reset at once, the cells beside a submerged ball held 1.3e-5 m³
            // less in the target than the liquid has, and the level lost it once they healed.)
            w = (seeded && v <= -far && p < -margin) || std::abs(v - p) <= tau_solid ? v : p;
        else w = std::abs(v - p) <= tau ? v : p;
        phi[c] = w;
        return w != v ? 1.0 : 0.0;
    }));
}

void pressure_labels(const CellLabels& occ, const Array3<float>& phi, double snap,
                     const Array3<float>* fill, CellLabels& out) {
    if (out.size() != occ.size()) out.resize(occ.size());
    const float lim = -float(snap);
    parallel_for_each(occ.count(), [&](size_t c) {
        const bool full = fill && occ[c] == kFluid && (*fill)[c] >= 1.0f;
        out[c] = occ[c] == kSolid ? uint8_t(kSolid) : (phi[c] < lim || full ? uint8_t(kFluid) : uint8_t(kAir));
    }, 16384);
}

void wet_labels(const CellLabels& occ, const CellLabels& pressure, CellLabels& out) {
    if (out.size() != occ.size()) out.resize(occ.size());
    parallel_for_each(occ.count(), [&](size_t c) {
        out[c] = (occ[c] == kFluid || pressure[c] == kFluid) ? uint8_t(kFluid) : occ[c];
    }, 16384);
}

void release_cut_surface_faces(const CellLabels& pressure, const FaceWeights& weights, const GridSpec& g,
                               FaceFlags& valid) {
    const Index3 n = g.n;
    for (int a = 0; a < 3; ++a) {
        const Index3 s = g.face_size(a);
        parallel_rows(s.y, s.z, [&](int j, int k) {
            for (int i = 0; i < s.x; ++i) {
                const float w = weights[a](i, j, k);
                if (!(w > 0.0f && w < 0.5f)) continue;
                Index3 lo{i, j, k};
                lo[a] -= 1;
                if (lo[a] < 0 || i >= n.x || j >= n.y || k >= n.z) continue;
                const uint8_t l = pressure(lo.x, lo.y, lo.z), h = pressure(i, j, k);
                if ((l == kFluid && h == kAir) || (l == kAir && h == kFluid)) valid[a](i, j, k) = 0;
            }
        });
    }
}

void mark_ballistic_faces(const CellLabels& occ, const CellLabels& pressure, const FaceWeights& weights,
                          const GridSpec& g, FaceFlags& valid, Array3<uint8_t>& near, Array3<uint8_t>& tmp) {
    const Index3 n = g.n;
    // near: a pressure FLUID cell in the 3x3x3 neighbourhood (diagonals too: beside an
    // obstacle the cell across a face is often solid). Three separable passes.
    if (near.size() != n) near.resize(n);
    {
        const uint8_t* pl = pressure.data();
        uint8_t* nr = near.data();
        parallel_chunks(g.cell_count(), 16384, [pl, nr](size_t b, size_t e) {
            for (size_t c = b; c < e; ++c) nr[c] = pl[c] == kFluid;
        });
    }
    axis_passes(near, tmp, [](uint8_t c, const uint8_t* lo, const uint8_t* hi) {
        return uint8_t(c | (lo ? *lo : 0) | (hi ? *hi : 0));
    });
    for (int a = 0; a < 3; ++a) {
        const Index3 s = g.face_size(a);
        parallel_rows(s.y, s.z, [&](int j, int k) {
            // The cells below (lo) and above (hi) face i of the row along a: rows of near and
            // occ, offset by one along x (null where outside the grid).
            uint8_t* v = &valid[a](0, j, k);
            const float* w = &weights[a](0, j, k);
            const int jb = a == 1 ? j - 1 : j, kb = a == 2 ? k - 1 : k;
            const bool row_lo = a == 0 || (a == 1 ? jb : kb) >= 0, row_hi = a == 0 || (a == 1 ? j : k) < n[a];
            const uint8_t* near_lo = row_lo ? &near(0, jb, kb) : nullptr;
            const uint8_t* near_hi = row_hi ? &near(0, j, k) : nullptr;
            const uint8_t* occ_lo = row_lo ? &occ(0, jb, kb) : nullptr;
            const uint8_t* occ_hi = row_hi ? &occ(0, j, k) : nullptr;
            const int shift = a == 0 ? 1 : 0;
            auto face = [&](int i) {
                if (v[i] || w[i] <= 0.0f) return;
                const int il = i - shift;
                const bool in_lo = near_lo && il >= 0, in_hi = near_hi && i < n.x;
                // Neither side is the resolved liquid or beside it; one side holds particles.
                if ((in_lo && near_lo[il]) || (in_hi && near_hi[i])) return;
                if ((in_lo && occ_lo[il] == kFluid) || (in_hi && occ_hi[i] == kFluid)) v[i] = 1;
            };
            // The faces with a cell on both sides, without a branch (the compiler vectorizes
            // it); the row's end faces along x, and rows beside the grid's sides, as above.
            if (!near_lo || !near_hi) {
                for (int i = 0; i < s.x; ++i) face(i);
                return;
            }
            const int i1 = a == 0 ? n.x : s.x;
            if (a == 0) face(0);
            const uint8_t* nl = near_lo - shift;
            const uint8_t* ol = occ_lo - shift;
            for (int i = shift; i < i1; ++i) {
                const bool open = !(w[i] <= 0.0f), beside = nl[i] | near_hi[i];
                const bool held = (ol[i] == kFluid) | (occ_hi[i] == kFluid);
                v[i] = uint8_t(v[i] | (open & !beside & held));
            }
            if (a == 0) face(n.x);
        });
    }
}

namespace {
/// tracked_volume's sum, and how many cells a move of the surface changes, growing (their
/// estimate in [0, 1), below the open fraction) and shrinking (in (0, 1]): a surface on a cell
/// face has its cells at exactly 0 and 1.
struct VolumeSum {
    double v = 0, grow = 0, shrink = 0;
};
VolumeSum sum_volume(const Array3<float>& phi, const GridSpec& g, const Array3<float>* open) {
    if (open && open->size() != phi.size()) open = nullptr;
    const double inv_dx = 1.0 / g.dx;
    return parallel_reduce_chunks(
        phi.count(), 8192, VolumeSum{},
        [&](size_t b, size_t e) {
            VolumeSum s;
            for (size_t c = b; c < e; ++c) {
                const double f = 0.5 - double(phi[c]) * inv_dx;  // unclamped: the ramp's ends count below
                const double cap = open ? double((*open)[c]) : 1.0;
                s.v += std::min(geometric_fraction(phi[c], inv_dx), cap);
                s.grow += (f >= 0.0 && f < 1.0 && f < cap) ? 1.0 : 0.0;
                s.shrink += (f > 0.0 && f <= 1.0 && f <= cap) ? 1.0 : 0.0;
            }
            return s;
        },
        [](VolumeSum a, VolumeSum b) { return VolumeSum{a.v + b.v, a.grow + b.grow, a.shrink + b.shrink}; });
}
}  // namespace

double tracked_volume(const Array3<float>& phi, const GridSpec& g, const Array3<float>* open) {
    return sum_volume(phi, g, open).v * g.dx * g.dx * g.dx;
}

double hold_tracked_volume(Array3<float>& phi, double target, const GridSpec& g, const Array3<float>* open) {
    const VolumeSum s = sum_volume(phi, g, open);
    const double error = target - s.v * g.dx * g.dx * g.dx;
    const double ramp = error > 0 ? s.grow : s.shrink;
    if (error == 0.0 || ramp <= 0.0) return 0.0;
    // At most a quarter cell a call (as the particles' correction): a few cells on the ramp
    // (a small drop, a source's first liquid) must not throw the whole surface across the band.
    const double shift = std::clamp(error / (ramp * g.dx * g.dx), -0.25 * g.dx, 0.25 * g.dx);
    // Within the band only, and never onto ±kFar·dx, which marks the cells off it
    // (surface::TrackedSurface finds the band from those values).
    const float far = float(kFar * g.dx), edge = std::nextafter(far, 0.0f);
    parallel_for_each(phi.count(), [&](size_t c) {
        const float p = phi[c];
        if (std::abs(p) < far) phi[c] = std::clamp(float(double(p) - shift), -edge, edge);
    }, 8192);
    return shift;
}

}  // namespace flipsim

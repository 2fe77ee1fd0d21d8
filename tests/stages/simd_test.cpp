// The vectorized particle kernels (simd/) against the scalar reference they replace: the same
// results to float round-off on random particles, including particles outside the domain
// (clamped sampling) and vector tails.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <limits>
#include <random>

#include "flipsim/core/parallel.h"
#include "flipsim/particles/binning.h"
#include "flipsim/particles/seeding.h"
#include "flipsim/simd/simd.h"
#if FLIPSIM_HAVE_HWY
#include "flipsim/simd/particle_kernels.h"
#endif
#include "flipsim/stages/density_correction.h"
#include "flipsim/stages/extrapolate.h"
#include "flipsim/stages/g2p.h"
#include "flipsim/stages/labels.h"
#include "flipsim/stages/level_set.h"
#include "flipsim/stages/p2g.h"
#include "flipsim/stages/surface.h"
#include "../test_util.h"

using namespace flipsim;

namespace {
/// Restores the switch and the instruction set whatever the test does.
struct SimdSwitch {
    bool was = simd_enabled();
    ~SimdSwitch() {
        set_simd_enabled(was);
        select_simd_target(-1);
    }
};

/// f() once per instruction set the kernels were compiled for and this processor runs (AVX-512,
/// AVX2, SSE4, ... and Highway's portable fallback), with the kernels on.
template <class F>
void for_each_target(F&& f) {
    const std::vector<std::string> targets = simd_targets();
    ASSERT_FALSE(targets.empty());
    for (size_t k = 0; k < targets.size(); ++k) {
        select_simd_target(int(k));
        set_simd_enabled(true);
        SCOPED_TRACE("instruction set " + targets[k]);
        ASSERT_EQ(std::string(simd_target()), targets[k]);
        f();
    }
    select_simd_target(-1);
}

bool have_kernels() {
    SimdSwitch s;
    set_simd_enabled(true);
    return simd_enabled();
}

MacVelocity random_field(const GridSpec& g, std::mt19937& rng, float scale) {
    MacVelocity v(g);
    std::uniform_real_distribution<float> u(-scale, scale);
    for (int a = 0; a < 3; ++a)
        for (float& f : v[a].span()) f = u(rng);
    return v;
}

/// Uniform in the domain grown by `margin` cells on every side, so some lie outside it.
Particles random_particles(const GridSpec& g, size_t n, double margin, std::mt19937& rng) {
    Particles p;
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::uniform_real_distribution<double> vel(-1.5, 1.5);
    for (size_t i = 0; i < n; ++i) {
        Vec3d x;
        for (int a = 0; a < 3; ++a) x[a] = g.origin[a] + (-margin + (g.n[a] + 2 * margin) * u(rng)) * g.dx;
        p.push_back(x, {vel(rng), vel(rng), vel(rng)});
    }
    return p;
}
}  // namespace

TEST(Simd, G2PAndAdvectionAgreeWithTheScalarReference) {
    if (!have_kernels()) GTEST_SKIP() << "built without the vectorized kernels (FLIPSIM_SIMD=OFF)";
    SimdSwitch keep;
    std::mt19937 rng(20261216);
    const GridSpec g = test::grid(17, 13, 11, 0.05, {-0.3, 0.1, 0.2});
    const MacVelocity vnew = random_field(g, rng, 2.0f), vold = random_field(g, rng, 2.0f);
    // 1003: not a multiple of any vector width, so every chunk ends in a tail.
    const Particles start = random_particles(g, 1003, 0.4, rng);
    const AdvectionScheme schemes[] = {AdvectionScheme::Euler, AdvectionScheme::RK2, AdvectionScheme::RK3,
                                       AdvectionScheme::RK4};
    for (const bool apic : {false, true})
    for (const AdvectionScheme scheme : schemes)
        for (const double flip : {0.0, 0.95}) {
            if (apic && flip > 0) continue;  // APIC runs at flip ratio 0
            Particles ref = start, ref_start;
            ref.set_affine(apic);
            set_simd_enabled(false);
            grid_to_particles_and_advect(vnew, vold, flip, 0.01, scheme, g, ref, &ref_start);
            for_each_target([&] {
            Particles vec = start, vec_start;
            vec.set_affine(apic);
            grid_to_particles_and_advect(vnew, vold, flip, 0.01, scheme, g, vec, &vec_start);
            double dv = 0, dx = 0, moved = 0, dc = 0, cmax = 0;
            for (size_t i = 0; i < start.size(); ++i) {
                for (int c = 0; apic && c < Particles::kAffineChannels; ++c) {
                    dc = std::max(dc, std::abs(double(ref.affine[c][i]) - double(vec.affine[c][i])));
                    cmax = std::max(cmax, std::abs(double(ref.affine[c][i])));
                }
                for (int c = 0; c < 6; ++c) {
                    const double d = std::abs(double(ref.channel(c)[i]) - double(vec.channel(c)[i]));
                    (c < 3 ? dx : dv) = std::max(c < 3 ? dx : dv, d);
                }
                for (int c = 0; c < 3; ++c) {
                    EXPECT_EQ(vec_start.channel(c)[i], start.channel(c)[i]);
                    moved = std::max(moved, std::abs(double(ref.channel(c)[i]) - double(start.channel(c)[i])));
                }
            }
            SCOPED_TRACE("scheme " + std::to_string(int(scheme)) + ", flip " + std::to_string(flip) + (apic ? ", APIC" : ""));
            if (apic) {
                // Gradients of a random field of magnitude 2 at dx = 0.05: up to ~80 1/s, and
                // differences of floats divided by dx (a wrong corner would be off by tens).
                EXPECT_GT(cmax, 20.0);
                EXPECT_LT(dc, 2e-4 * cmax);
            }
            // Fields of magnitude 2, FLIP sums up to 5.5 and positions up to 1: the float kernel's
            // round-off (tens of ulps; a wrong stencil would be off by order 1).
            EXPECT_LT(dv, 1e-5);
            EXPECT_LT(dx, 1e-6);
            EXPECT_GT(moved, 0.01);  // the step moved the particles far more than that
            });
        }
}

TEST(Simd, LevelSetAgreesWithTheScalarReference) {
    if (!have_kernels()) GTEST_SKIP() << "built without the vectorized kernels (FLIPSIM_SIMD=OFF)";
    SimdSwitch keep;
    for (const unsigned seed : {1u, 2u, 3u}) {
        std::mt19937 rng(seed);
        const GridSpec g = test::grid(26, 23, 21, 0.05);
        SeedParams sp;
        sp.seed = seed;
        // A sphere and a slab on the floor: surfaces in the middle of the domain and at walls.
        Particles p = seed_liquids({{Shape::sphere({0.6, 0.6, 0.5}, 0.28), {0, 0, 0}},
                                    {Shape::box({0, 0, 0}, {1.3, 0.22, 1.05}), {0, 0, 0}}},
                                   g, sp);
        ParticleBins bins;
        BinScratch scratch;
        bin_particles(p, g, bins, scratch);
        CellLabels labels;
        label_cells(bins, g, labels);
        Array3<float> phi_ref, phi_vec, frac_ref, frac_vec;
        set_simd_enabled(false);
        build_liquid_phi(p, bins, labels, g, LevelSetParams{}, 8, phi_ref, &frac_ref);
        for_each_target([&] {
        build_liquid_phi(p, bins, labels, g, LevelSetParams{}, 8, phi_vec, &frac_vec);
        double dphi = 0, dfrac = 0;
        size_t band = 0;
        for (size_t c = 0; c < phi_ref.count(); ++c) {
            dphi = std::max(dphi, std::abs(double(phi_ref[c]) - double(phi_vec[c])));
            dfrac = std::max(dfrac, std::abs(double(frac_ref[c]) - double(frac_vec[c])));
            band += std::abs(phi_ref[c]) < 1.5 * g.dx;
        }
        SCOPED_TRACE("seed " + std::to_string(seed));
        EXPECT_GT(band, 500u);
        EXPECT_LT(dphi, 1e-5 * g.dx);
        EXPECT_LT(dfrac, 1e-4);
        });
    }
}

TEST(Simd, P2GIsBitwiseTheScalarReference) {
    if (!have_kernels()) GTEST_SKIP() << "built without the vectorized kernels (FLIPSIM_SIMD=OFF)";
    SimdSwitch keep;
    for (const unsigned seed : {7u, 8u}) {
        std::mt19937 rng(seed);
        // Sizes that leave partial tiles; particles also outside the domain.
        const GridSpec g = test::grid(19, 21, 35, 0.05, {0.5, -0.2, 0.0});
        Particles p = random_particles(g, 20011, 0.6, rng);
        if (seed == 8) {  // APIC: each particle also spreads its affine velocity
            p.set_affine(true);
            std::uniform_real_distribution<float> c(-20.0f, 20.0f);
            for (auto& ch : p.affine)
                for (float& v : ch) v = c(rng);
        }
        ParticleBins bins;
        BinScratch scratch;
        bin_particles(p, g, bins, scratch);
        MacVelocity ref, vec;
        FaceFlags ref_valid, vec_valid;
        set_simd_enabled(false);
        particles_to_grid(p, bins, g, ref, ref_valid);
        for_each_target([&] {
        particles_to_grid(p, bins, g, vec, vec_valid);
        size_t faces = 0;
        for (int a = 0; a < 3; ++a)
            for (size_t f = 0; f < ref[a].count(); ++f) {
                // The scatter does the same float operations in the same order: the same bits.
                ASSERT_EQ(ref[a][f], vec[a][f]) << "component " << a << ", face " << f;
                ASSERT_EQ(ref_valid[a][f], vec_valid[a][f]);
                faces += ref_valid[a][f];
            }
        EXPECT_GT(faces, 20000u);
        });
    }
}

// Binning's vectorized cell index against GridSpec::cell_of: the same bins and the same order,
// bit for bit, for particles inside, on cell faces, outside the domain, far outside and NaN.
TEST(Simd, BinningIsBitwiseTheScalarReference) {
    if (!have_kernels()) GTEST_SKIP() << "built without the vectorized kernels (FLIPSIM_SIMD=OFF)";
    SimdSwitch keep;
    std::mt19937 rng(42);
    const GridSpec g = test::grid(21, 13, 17, 0.05, {-0.2, 0.3, 0.0});
    Particles p = random_particles(g, 30011, 0.7, rng);
    for (size_t i = 0; i < p.size(); i += 97) p.x[i] = float(g.origin.x + 0.05 * double(i % 21));  // on faces
    p.y[5] = std::numeric_limits<float>::quiet_NaN();
    p.z[6] = 1e30f;
    p.x[7] = -1e30f;
    p.x[8] = std::numeric_limits<float>::infinity();
    Particles ref = p;
    ParticleBins ref_bins;
    BinScratch ref_scratch;
    set_simd_enabled(false);
    bin_particles(ref, g, ref_bins, ref_scratch);
    for (size_t i = 0; i < ref.size(); ++i) {  // the reference is GridSpec::cell_of
        const Index3 c = g.cell_of({ref.x[i], ref.y[i], ref.z[i]});
        const size_t cell = g.cell_index(c.x, c.y, c.z);
        ASSERT_TRUE(ref_bins.begin(cell) <= i && i < ref_bins.end(cell));
    }
    for_each_target([&] {
        Particles vec = p;
        ParticleBins bins;
        BinScratch scratch;
        bin_particles(vec, g, bins, scratch);
        ASSERT_EQ(bins.cell_start, ref_bins.cell_start);
        for (int c = 0; c < Particles::kChannels; ++c)
            for (size_t i = 0; i < vec.size(); ++i) {
                const float a = vec.channel(c)[i], b = ref.channel(c)[i];
                ASSERT_TRUE(a == b || (a != a && b != b)) << "channel " << c << ", particle " << i;
            }
    });
}

// The surface meshes' per-cell kernel sums (stages/level_set.h kernel_sums_at) against their
// scalar loop: the same sums to float round-off, for 8 and 27 points (an odd count: the kernel
// takes two points a pass), offsets within and beyond the kernel's reach, and padded lists.
TEST(Simd, SurfaceKernelSumsAgreeWithTheScalarReference) {
    if (!have_kernels()) GTEST_SKIP() << "built without the vectorized kernels (FLIPSIM_SIMD=OFF)";
    SimdSwitch keep;
    std::mt19937 rng(11);
    const float dx = 0.02f, R = 2.0f * dx, inv_R2 = 1.0f / (R * R);
    std::uniform_real_distribution<float> u(-2.6f * dx, 2.6f * dx);
    for (const size_t np : {size_t(1), size_t(15), size_t(16), size_t(333), size_t(1000)}) {
        for (const int s : {2, 3}) {
            const size_t padded = (np + kKernelSumPad - 1) / kKernelSumPad * kKernelSumPad;
            std::vector<float> ex(padded, 1e12f), ey(padded, 1e12f), ez(padded, 1e12f);
            for (size_t q = 0; q < np; ++q) { ex[q] = u(rng); ey[q] = u(rng); ez[q] = u(rng); }
            std::vector<float> o;
            for (int c = 0; c < s; ++c)
                for (int b = 0; b < s; ++b)
                    for (int a = 0; a < s; ++a)
                        for (const int i : {a, b, c}) o.push_back((float(i) + 0.5f) * dx / float(s) - 0.5f * dx);
            const int nv = s * s * s;
            std::vector<float> ref(size_t(4 * nv)), vec(size_t(4 * nv));
            set_simd_enabled(false);
            kernel_sums_at(ex.data(), ey.data(), ez.data(), padded, o.data(), nv, inv_R2, ref.data());
            SCOPED_TRACE("particles " + std::to_string(np) + ", scale " + std::to_string(s));
            double total = 0;
            for (int v = 0; v < nv; ++v) total += ref[size_t(4 * v)];
            if (np >= 333) {
                EXPECT_GT(total, 1.0);  // the points do see particles
            }
            for_each_target([&] {
                kernel_sums_at(ex.data(), ey.data(), ez.data(), padded, o.data(), nv, inv_R2, vec.data());
#if FLIPSIM_HAVE_HWY
                // What ran is the kernel itself, not the scalar loop.
                std::vector<float> direct(vec.size());
                simd::kernel_sums_at(ex.data(), ey.data(), ez.data(), padded, o.data(), nv, inv_R2, direct.data());
                for (size_t q = 0; q < vec.size(); ++q) ASSERT_EQ(vec[q], direct[q]);
#endif
                for (int v = 0; v < nv; ++v) {
                    const double w = ref[size_t(4 * v)];
                    EXPECT_NEAR(vec[size_t(4 * v)], w, 1e-5 * (w + 1.0)) << "point " << v;
                    for (int a = 1; a < 4; ++a)
                        EXPECT_NEAR(vec[size_t(4 * v + a)], ref[size_t(4 * v + a)], 1e-5 * (w + 1.0) * R)
                            << "point " << v << ", axis " << a;
                }
            });
        }
    }
}

// The tracked surface's advection (stages/surface.h), vectorized along rows, against the double
// reference: the same φ to float round-off on a random velocity field that moves it cells far,
// with rows that end in a scalar rest (nx 21, 13), departure points clamped at the walls, and
// far cells (|φ| >= 2 dx) copied unchanged.
TEST(Simd, SurfaceAdvectionAgreesWithTheScalarReference) {
    if (!have_kernels()) GTEST_SKIP() << "built without the vectorized kernels (FLIPSIM_SIMD=OFF)";
    SimdSwitch keep;
    for (const int nx : {21, 13, 32}) {
        std::mt19937 rng{unsigned(nx)};
        const GridSpec g = test::grid(nx, 14, 11, 0.05, {-0.3, 0.1, 0.2});
        const MacVelocity vel = random_field(g, rng, 3.0f);
        Array3<float> phi(g.n);
        const Vec3d c = g.origin + Vec3d(0.5 * nx, 6.0, 5.0) * g.dx;
        for (int k = 0; k < g.n.z; ++k)
            for (int j = 0; j < g.n.y; ++j)
                for (int i = 0; i < g.n.x; ++i)
                    phi(i, j, k) = float(std::clamp(length(g.cell_center(i, j, k) - c) - 4.0 * g.dx, -kFar * g.dx, kFar * g.dx));
        Array3<float> ref, vec;
        set_simd_enabled(false);
        advect_surface_phi(phi, vel, 0.02, g, ref);
        for_each_target([&] {
            advect_surface_phi(phi, vel, 0.02, g, vec);
            SCOPED_TRACE("nx " + std::to_string(nx));
#if FLIPSIM_HAVE_HWY
            {
                // The kernel, called directly on a row through the sphere: it does whole
                // vectors (all of a 32-cell row on any target up to 16 lanes), and the stage
                // gave exactly its values there.
                simd::G2PArgs a;
                simd::set_velocity(a, vel, g, 0.02);
                const int n[3] = {g.n.x, g.n.y, g.n.z};
                Array3<float> direct(g.n, 0.0f);
                const size_t done = simd::advect_surface_row(a, phi.data(), n, 6, 5, float((kFar - 1.0) * g.dx), false, direct.data());
                if (nx == 32) {
                    EXPECT_EQ(done, 32u);
                }
                for (size_t i = 0; i < done; ++i) ASSERT_EQ(direct(int(i), 6, 5), vec(int(i), 6, 5)) << "cell " << i;
            }
#endif
            double d = 0, moved = 0;
            size_t band = 0;
            for (size_t q = 0; q < phi.count(); ++q) {
                d = std::max(d, std::abs(double(ref[q]) - double(vec[q])));
                moved = std::max(moved, std::abs(double(ref[q]) - double(phi[q])));
                if (std::abs(phi[q]) >= float((kFar - 1.0) * g.dx)) EXPECT_EQ(vec[q], phi[q]);
                else ++band;
            }
            EXPECT_GT(band, 300u);
            EXPECT_GT(moved, 0.5 * g.dx);   // 3 m/s over 0.02 s: cells far
            EXPECT_LT(d, 2e-4 * g.dx);  // float round-off of values of a few dx
        });
    }
}

// The extrapolation's row kernel against the scalar loop: the same bits for every face and
// flag, with liquid blobs and isolated valid faces (candidates at the rows' ends, beside the
// grid's sides and in rows shorter than a vector), NaN in the faces that are not valid (never
// read), -0 among the valid values, any layer count and thread count.
TEST(Simd, ExtrapolationIsBitwiseTheScalarReference) {
    if (!have_kernels()) GTEST_SKIP() << "built without the vectorized kernels (FLIPSIM_SIMD=OFF)";
    SimdSwitch keep;
    struct Case {
        int nx, ny, nz, layers;
    };
    for (const Case c : {Case{19, 21, 35, 5}, Case{3, 5, 4, 2}, Case{64, 9, 7, 3}, Case{33, 12, 10, 1}}) {
        SCOPED_TRACE("grid " + std::to_string(c.nx) + " x " + std::to_string(c.ny) + " x " + std::to_string(c.nz));
        std::mt19937 rng{unsigned(c.nx * 131 + c.nz)};
        const GridSpec g = test::grid(c.nx, c.ny, c.nz, 0.1);
        std::uniform_real_distribution<float> val(-2.0f, 2.0f), unit(0.0f, 1.0f);
        MacVelocity vel0(g);
        FaceFlags valid0;
        valid0.resize(g);
        const Vec3d blob[2] = {Vec3d(0.3 * c.nx, 0.4 * c.ny, 0.5 * c.nz), Vec3d(0.9 * c.nx, 0.8 * c.ny, 0.2 * c.nz)};
        size_t valid_faces = 0;
        for (int a = 0; a < 3; ++a) {
            const Index3 s = g.face_size(a);
            for (int k = 0; k < s.z; ++k)
                for (int j = 0; j < s.y; ++j)
                    for (int i = 0; i < s.x; ++i) {
                        const Vec3d p(i, j, k);
                        const bool in = length(p - blob[0]) < 0.25 * c.nx || length(p - blob[1]) < 2.5 || unit(rng) < 0.03f;
                        valid0[a](i, j, k) = uint8_t(in);
                        valid_faces += in;
                        const float v = unit(rng) < 0.1f ? -0.0f : val(rng);
                        vel0[a](i, j, k) = in ? v : std::numeric_limits<float>::quiet_NaN();
                    }
        }
        MacVelocity ref = vel0, vec;
        FaceFlags ref_valid = valid0, vec_valid;
        FaceFlags scratch;
        set_simd_enabled(false);
        extrapolate_velocity(c.layers, g, ref_valid, ref, scratch);
        size_t gained = 0;
        for (int a = 0; a < 3; ++a)
            for (size_t f = 0; f < ref[a].count(); ++f) gained += ref_valid[a][f] && !valid0[a][f];
        EXPECT_GT(gained, valid_faces / 4);
        for_each_target([&] {
            for (const int threads : {1, 3}) {
                ThreadLimit limit(threads);
                vec = vel0;
                vec_valid = valid0;
                extrapolate_velocity(c.layers, g, vec_valid, vec, scratch);
                for (int a = 0; a < 3; ++a)
                    for (size_t f = 0; f < ref[a].count(); ++f) {
                        ASSERT_EQ(ref_valid[a][f], vec_valid[a][f]) << "component " << a << ", face " << f;
                        ASSERT_EQ(std::bit_cast<uint32_t>(ref[a][f]), std::bit_cast<uint32_t>(vec[a][f]))
                            << "component " << a << ", face " << f << ": " << ref[a][f] << " vs " << vec[a][f];
                    }
            }
        });
    }
#if FLIPSIM_HAVE_HWY
    // The kernel itself takes a long range (so the stage above used it) and refuses a short one.
    std::vector<uint8_t> f(40, 0), none(40, 0), out_flag(40, 0);
    std::vector<float> u(40, 0.0f);
    f[20] = 1;
    u[20] = 3.0f;
    out_flag = f;
    const simd::ExtrapolateRow r{{f.data(), none.data(), none.data(), none.data(), none.data()},
                                 {u.data(), u.data(), u.data(), u.data(), u.data()}, u.data(), out_flag.data()};
    int got[2];
    ASSERT_TRUE(simd::extrapolate_row(r, 1, 38, got));
    EXPECT_EQ(got[0], 19);
    EXPECT_EQ(got[1], 21);
    EXPECT_EQ(u[19], 3.0f);
    EXPECT_EQ(u[21], 3.0f);
    EXPECT_EQ(out_flag[19] + out_flag[21], 2);
    EXPECT_FALSE(simd::extrapolate_row(r, 5, 5, got));
#endif
}

TEST(Simd, VolumeCorrectionAgreesWithTheScalarReference) {
    if (!have_kernels()) GTEST_SKIP() << "built without the vectorized kernels (FLIPSIM_SIMD=OFF)";
    SimdSwitch keep;
    std::mt19937 rng(20261218);
    const GridSpec g = test::grid(21, 17, 13, 0.05, {0.1, -0.2, 0.3});
    // Liquid in the lower 10 rows at 8 particles a cell on average, random (so some cells are
    // beyond the dead zone either way), with a clump of 12 more a cell inside: a displacement
    // both deep (the clump) and at the surface (the volume source).
    Particles start;
    std::uniform_real_distribution<double> u(0.0, 1.0);
    auto add = [&](Vec3d lo, Vec3d hi, size_t n) {
        for (size_t q = 0; q < n; ++q) {
            Vec3d x;
            for (int a = 0; a < 3; ++a) x[a] = g.origin[a] + (lo[a] + (hi[a] - lo[a]) * u(rng)) * g.dx;
            start.push_back(x, {0, 0, 0});
        }
    };
    add({0, 0, 0}, {21, 10, 13}, 8 * 21 * 10 * 13);
    add({6, 2, 4}, {12, 6, 9}, 12 * 6 * 4 * 5);
    ParticleBins bins;
    BinScratch bs;
    bin_particles(start, g, bins, bs);
    const FaceWeights weights = domain_face_weights(g);
    DensityCorrectionParams prm;
    prm.volume_error = 0.02 * 21 * 13 * g.dx * g.dx * g.dx;  // a fiftieth of a cell layer
    DensityScratch scratch;
    Particles ref = start;
    set_simd_enabled(false);
    const DensityCorrectionStats st = correct_particle_density(g, weights, prm, bins, scratch, ref);
    ASSERT_GT(st.iterations, 0);
    double moved = 0;
    for (size_t q = 0; q < start.size(); ++q)
        for (int c = 0; c < 3; ++c) moved = std::max(moved, std::abs(double(ref.channel(c)[q]) - double(start.channel(c)[q])));
    EXPECT_GT(moved, 0.05 * g.dx);
    for_each_target([&] {
        for (const int threads : {1, 3}) {
            ThreadLimit limit(threads);
            Particles vec = start;
            correct_particle_density(g, weights, prm, bins, scratch, vec);
            double dx = 0;
            for (size_t q = 0; q < start.size(); ++q)
                for (int c = 0; c < 3; ++c) dx = std::max(dx, std::abs(double(ref.channel(c)[q]) - double(vec.channel(c)[q])));
            // Displacements of a quarter cell at most, sampled in float against double: round-off
            // of the positions (a wrong stencil would be off by a good part of `moved`).
            EXPECT_LT(dx, 1e-6) << threads << " threads";
        }
    });
    // The displacement's faces lent by the caller (DensityScratch::shared_disp: the simulation's
    // saved velocity, left holding the last substep's), here full of other values: the same bits
    // as the correction's own faces, scalar and vectorized.
    for (bool simd : {false, true}) {
        set_simd_enabled(simd);
        DensityScratch own, lent;
        MacVelocity faces;
        faces.resize(g);
        for (int a = 0; a < 3; ++a)
            for (size_t f = 0; f < faces[a].count(); ++f) faces[a][f] = float(7.0 * u(rng) - 3.0);
        lent.shared_disp = &faces;
        Particles a = start, b = start;
        correct_particle_density(g, weights, prm, bins, own, a);
        correct_particle_density(g, weights, prm, bins, lent, b);
        EXPECT_EQ(lent.disp.u.count(), 0u);  // its own faces never allocated
        for (int c = 0; c < 3; ++c) EXPECT_EQ(a.channel(c), b.channel(c)) << (simd ? "vectorized" : "scalar");
    }
}

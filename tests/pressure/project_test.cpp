// Pressure projection: divergence-free to tolerance, idempotent, hydrostatic, deterministic,
// and the ghost-fluid free surface converges at second order where p = 0 in air is first order.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "flipsim/core/parallel.h"
#include "flipsim/grid/operators.h"
#include "flipsim/particles/seeding.h"
#include "flipsim/pressure/multigrid.h"
#include "flipsim/simd/simd.h"
#include "flipsim/stages/project.h"
#include "../test_util.h"
#include "sphere_poisson.h"

using namespace flipsim;

namespace {
struct Problem {
    GridSpec g;
    CellLabels labels;
    Array3<float> phi;
    FaceWeights weights;
    MacVelocity vel;
};

/// Liquid where phi(cell centre) < 0 on an n³ unit grid with closed walls; velocity zero.
template <class F>
Problem liquid_where(Index3 n, double dx, F&& phi_of) {
    Problem p;
    p.g = test::grid(n.x, n.y, n.z, dx);
    p.labels.resize(p.g.n, kAir);
    p.phi.resize(p.g.n, 0.0f);
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i) {
                const double phi = phi_of(p.g.cell_center(i, j, k));
                p.phi(i, j, k) = float(phi);
                p.labels(i, j, k) = p.phi(i, j, k) < 0 ? kFluid : kAir;
            }
    p.weights = domain_face_weights(p.g);
    p.vel.resize(p.g);
    return p;
}
template <class F>
Problem liquid_where(int n, F&& phi_of) {
    return liquid_where(Index3{n, n, n}, 1.0 / n, phi_of);
}

/// A ball of liquid (plus a floor layer) with a random velocity field; walls closed.
Problem random_ball(int n, uint64_t seed = 5) {
    Problem p = liquid_where(n, [](Vec3d x) {
        return std::min(length(x - Vec3d(0.5, 0.55, 0.45)) - 0.3, x.y - 0.15);
    });
    for (int a = 0; a < 3; ++a)
        for (size_t f = 0; f < p.vel[a].count(); ++f) p.vel[a][f] = float(2 * hash_uniform(seed, f, a) - 1);
    apply_solid_boundary(p.weights, p.vel);
    return p;
}

ProjectParams params(double tol = 1e-6) {
    ProjectParams pp;
    pp.tolerance = tol;
    pp.max_iterations = 5000;
    pp.dt = 0.01;
    return pp;
}
}  // namespace

TEST(Project, DivergenceAfterProjectionIsAtSolverTolerance) {
    Problem p = random_ball(24);
    const double before = max_fluid_divergence(p.vel, p.labels, p.g);
    ProjectScratch s;
    const ProjectStats st = project(p.labels, p.phi, p.weights, p.g, params(1e-6), s, p.vel);
    EXPECT_TRUE(st.converged);
    EXPECT_GT(st.iterations, 5);
    const double after = max_fluid_divergence(p.vel, p.labels, p.g);
    EXPECT_GT(before, 10.0);
    EXPECT_LE(after, 2e-6 * before) << "before " << before << " after " << after;
}

TEST(Project, ProjectingTwiceChangesNothing) {
    Problem p = random_ball(20);
    ProjectScratch s;
    project(p.labels, p.phi, p.weights, p.g, params(1e-8), s, p.vel);
    const MacVelocity once = p.vel;
    project(p.labels, p.phi, p.weights, p.g, params(1e-8), s, p.vel);
    double change = 0, size = 0;
    for (int a = 0; a < 3; ++a)
        for (size_t f = 0; f < once[a].count(); ++f) {
            change = std::max(change, double(std::abs(p.vel[a][f] - once[a][f])));
            size = std::max(size, double(std::abs(once[a][f])));
        }
    EXPECT_LE(change, 1e-5 * size);
}

TEST(Project, HydrostaticSlabHasPressureRhoGDepthAndNoFlow) {
    // Liquid below y = h; one substep of gravity; the projection must cancel it exactly.
    const int n = 16;
    const double h = 0.53, g_acc = 9.81, dt = 0.02, rho = 1000;
    Problem p = liquid_where(n, [&](Vec3d x) { return x.y - h; });
    p.vel.v.fill(float(-g_acc * dt));
    apply_solid_boundary(p.weights, p.vel);
    ProjectParams pp = params(1e-10);
    pp.dt = dt;
    pp.density = rho;
    ProjectScratch s;
    project(p.labels, p.phi, p.weights, p.g, pp, s, p.vel);
    const Array3<float> pressure = pressure_field(s, p.g, pp);
    for (int j = 0; j < n; ++j) {
        const double y = p.g.cell_center(3, j, 5).y;
        if (y < h) {
            EXPECT_NEAR(pressure(3, j, 5), rho * g_acc * (h - y), 1e-3 * rho * g_acc * h) << "j " << j;
        }
    }
    for (int j = 0; j <= 8; ++j)  // every face at or below the surface
        for (int k = 0; k < n; ++k)
            for (int i = 0; i < n; ++i) EXPECT_NEAR(p.vel.v(i, j, k), 0.0, 1e-6);
}

TEST(Project, ClosedFullContainerIsSolvable) {
    // No air at all: the Neumann problem is singular; the solver pins a cell and must still
    // make the field divergence-free.
    const int n = 12;
    Problem p = liquid_where(n, [](Vec3d) { return -1.0; });
    for (int a = 0; a < 3; ++a)
        for (size_t f = 0; f < p.vel[a].count(); ++f) p.vel[a][f] = float(hash_uniform(9, f, a) - 0.5);
    apply_solid_boundary(p.weights, p.vel);
    const double before = max_fluid_divergence(p.vel, p.labels, p.g);
    ProjectScratch s;
    const ProjectStats st = project(p.labels, p.phi, p.weights, p.g, params(1e-8), s, p.vel);
    EXPECT_TRUE(st.converged);
    EXPECT_LE(max_fluid_divergence(p.vel, p.labels, p.g), 1e-5 * before);
}

TEST(Project, AirFreeRegionsArePinnedAtTheirLowestUnknown) {
    // Random FLUID, AIR and SOLID cells and random closed faces make many regions, some without
    // air; build_poisson must find exactly those a flood fill over the open faces finds, and
    // pin each at its lowest unknown. The larger grids have unknowns for several of the
    // search's parallel chunks (8192 each), with runs and regions across chunk ends.
    struct Case { unsigned seed; int nx, ny, nz; };
    for (const Case cs : {Case{1, 13, 11, 9}, Case{2, 13, 11, 9}, Case{3, 13, 11, 9}, Case{4, 13, 11, 9},
                          Case{5, 47, 40, 36}, Case{6, 61, 29, 33}}) {
        const unsigned seed = cs.seed;
        std::mt19937 rng(seed);
        std::uniform_real_distribution<double> u01(0.0, 1.0);
        const GridSpec g = test::grid(cs.nx, cs.ny, cs.nz, 0.1);
        const Index3 n = g.n;
        CellLabels labels(n, kSolid);
        Array3<float> phi(n, -1.0f);
        // Along x, runs of FLUID of 1 to 8 cells between gaps of SOLID (1 to 3), so runs in
        // rows beside each other overlap in every way; a few AIR cells.
        std::uniform_int_distribution<int> run(1, 8), gap(1, 2 + int(seed % 2));
        for (int k = 0; k < n.z; ++k)
            for (int j = 0; j < n.y; ++j)
                for (int i = int(u01(rng) * 3); i < n.x;) {
                    for (int e = std::min(n.x, i + run(rng)); i < e; ++i)
                        labels(i, j, k) = u01(rng) < 0.004 ? kAir : kFluid;
                    i += gap(rng);
                }
        FaceWeights w = domain_face_weights(g);
        for (int a = 0; a < 3; ++a)
            for (float& f : w[a].span())
                if (f > 0 && u01(rng) < 0.3) f = 0.0f;
        PoissonSystem A, A1;
        build_poisson(labels, phi, w, PoissonOptions{}, A);
        {
            ThreadLimit one(1);
            build_poisson(labels, phi, w, PoissonOptions{}, A1);
        }
        ASSERT_EQ(A1.neumann_region, A.neumann_region) << "seed " << seed << ": 1 thread against all";
        // The reference: regions of FLUID cells joined by open faces; a region has air when one
        // of its cells has an open face to an AIR cell or the domain's side, or none to a FLUID
        // or AIR cell (it is decoupled).
        std::vector<int32_t> region(A.size(), -1);
        std::vector<uint8_t> has_air;
        std::vector<int32_t> lowest;
        for (size_t s0 = 0; s0 < A.size(); ++s0) {
            if (region[s0] >= 0) continue;
            const int32_t id = int32_t(lowest.size());
            lowest.push_back(int32_t(s0));
            has_air.push_back(0);
            std::vector<size_t> todo{s0};
            region[s0] = id;
            while (!todo.empty()) {
                const size_t uu = todo.back();
                todo.pop_back();
                const auto [i, j, k] = unflat_index(n, A.cell_of_unknown[uu]);
                bool open = false;
                for (int a = 0; a < 3; ++a)
                    for (const int side : {0, 1}) {
                        Index3 f{i, j, k}, c{i, j, k};
                        f[a] += side;
                        c[a] += side ? 1 : -1;
                        if (w[a](f.x, f.y, f.z) <= 0) continue;
                        const bool outside = c[a] < 0 || c[a] >= n[a];
                        if (outside || labels(c.x, c.y, c.z) == kAir) { has_air[size_t(id)] = 1; open = true; continue; }
                        if (labels(c.x, c.y, c.z) != kFluid) continue;  // a SOLID-labelled cell couples nothing
                        open = true;
                        const int32_t v = A.unknown_of_cell[flat_index(n, c.x, c.y, c.z)];
                        if (region[size_t(v)] < 0) { region[size_t(v)] = id; todo.push_back(size_t(v)); }
                    }
                if (!open) has_air[size_t(id)] = 1;
            }
        }
        size_t pinned = 0, free_regions = 0;
        for (size_t r = 0; r < lowest.size(); ++r) free_regions += !has_air[r];
        for (size_t uu = 0; uu < A.size(); ++uu) {
            const int32_t r = region[uu];
            ASSERT_EQ(A.neumann_region[uu], has_air[size_t(r)] ? -1 : lowest[size_t(r)]) << "seed " << seed << ", unknown " << uu;
            pinned += A.neumann_region[uu] == int32_t(uu);
        }
        std::printf("seed %u: %zu unknowns, %zu regions, %zu without air\n", seed, A.size(), lowest.size(), free_regions);
        EXPECT_EQ(pinned, free_regions);
        EXPECT_EQ(A.neumann_free, free_regions == 0);
        EXPECT_GE(free_regions, 2u) << "seed " << seed;  // the case is a test of the search
        EXPECT_GE(lowest.size() - free_regions, 10u) << "seed " << seed;
    }
}

TEST(Project, PressureIsBitwiseTheSameForAnyThreadCount) {
    std::vector<double> first;
    for (int threads : {1, 2, 4}) {
        ThreadLimit limit(threads);
        Problem p = random_ball(20);
        ProjectScratch s;
        project(p.labels, p.phi, p.weights, p.g, params(1e-6), s, p.vel);
        if (first.empty()) first = s.pressure;
        else EXPECT_EQ(s.pressure, first) << threads << " threads";
    }
}

TEST(Project, GhostFluidSurfaceIsSecondOrderWherePlainDirichletIsFirst) {
    using test::sphere_poisson_error;
    const double g32 = sphere_poisson_error(32, true), g64 = sphere_poisson_error(64, true),
                 g128 = sphere_poisson_error(128, true);
    const double p32 = sphere_poisson_error(32, false), p64 = sphere_poisson_error(64, false),
                 p128 = sphere_poisson_error(128, false);
    const double ghost_order = std::log2(g32 / g128) / 2, plain_order = std::log2(p32 / p128) / 2;
    RecordProperty("ghost_fluid_errors", std::to_string(g32) + " " + std::to_string(g64) + " " + std::to_string(g128));
    RecordProperty("plain_errors", std::to_string(p32) + " " + std::to_string(p64) + " " + std::to_string(p128));
    std::printf("ghost fluid max error %.3e %.3e %.3e (order %.2f); p=0 in air %.3e %.3e %.3e (order %.2f)\n",
                g32, g64, g128, ghost_order, p32, p64, p128, plain_order);
    EXPECT_GE(ghost_order, 1.8);
    EXPECT_GE(std::log2(g64 / g128), 1.6);
    EXPECT_LT(plain_order, 1.3);
    EXPECT_LT(g128, p128 / 10);
}

namespace {
PoissonSystem ball_system(int n) {
    Problem p = random_ball(n);
    PoissonSystem A;
    build_poisson(p.labels, p.phi, p.weights, PoissonOptions{}, A);
    return A;
}
}  // namespace

TEST(Multigrid, MgpcgAndMic0PcgAgreeOnTheGhostFluidSystem) {
    const PoissonSystem A = ball_system(32);
    ASSERT_TRUE(multigrid_applicable(A));
    std::vector<double> b(A.size()), x1(A.size()), x2(A.size());
    for (size_t u = 0; u < b.size(); ++u) b[u] = hash_uniform(4, u, 0) - 0.5;
    PcgScratch s;
    MultigridPreconditioner mg;
    ASSERT_TRUE(solve_mic0_pcg(A, b, x1, 1e-9, 5000, s).converged);
    ASSERT_TRUE(solve_mgpcg(A, b, x2, 1e-9, 5000, s, mg).converged);
    double d = 0, m = 0;
    for (size_t u = 0; u < b.size(); ++u) {
        d = std::max(d, std::abs(x1[u] - x2[u]));
        m = std::max(m, std::abs(x1[u]));
    }
    EXPECT_LT(d, 1e-6 * m);
}

TEST(Multigrid, WarmStartReachesTheSameToleranceInFewerIterations) {
    // A guess near the solution (the last substep's pressure, in a simulation) leaves a small
    // residual; CG must still stop on the same max|r| <= tol·max|b| test.
    const PoissonSystem A = ball_system(32);
    std::vector<double> b(A.size()), x(A.size());
    for (size_t u = 0; u < b.size(); ++u) b[u] = hash_uniform(4, u, 0) - 0.5;
    PcgScratch s;
    MultigridPreconditioner mg;
    for (int mgpcg = 0; mgpcg < 2; ++mgpcg) {
        auto solve = [&](std::vector<double>& v, bool guess) {
            return mgpcg ? solve_mgpcg(A, b, v, 1e-8, 5000, s, mg, guess)
                         : solve_mic0_pcg(A, b, v, 1e-8, 5000, s, guess);
        };
        const SolveResult cold = solve(x, false);
        ASSERT_TRUE(cold.converged);
        std::vector<double> y(x.size());
        for (size_t u = 0; u < y.size(); ++u) y[u] = x[u] * (1.0 + 1e-3 * (hash_uniform(5, u, 0) - 0.5));
        const SolveResult warm = solve(y, true);
        ASSERT_TRUE(warm.converged);
        EXPECT_LT(warm.iterations, cold.iterations) << (mgpcg ? "MGPCG" : "MIC(0)");
        std::vector<double> ay(y.size());
        apply_poisson(A, y, ay);
        double r = 0;
        for (size_t u = 0; u < y.size(); ++u) r = std::max(r, std::abs(b[u] - ay[u]));
        EXPECT_LE(r, 1.01e-8 * max_abs(b));
        // The exact solution as the guess: no iteration at all.
        std::vector<double> z = x;
        const SolveResult none = solve(z, true);
        EXPECT_LE(none.iterations, 1);
    }
}

TEST(Multigrid, IterationCountStaysFlatAsTheGridGrows) {
    int it[2];
    int idx = 0;
    for (int n : {32, 64}) {
        const PoissonSystem A = ball_system(n);
        std::vector<double> b(A.size()), x(A.size());
        for (size_t u = 0; u < b.size(); ++u) b[u] = hash_uniform(4, u, 0) - 0.5;
        PcgScratch s;
        MultigridPreconditioner mg;
        const SolveResult r = solve_mgpcg(A, b, x, 1e-6, 5000, s, mg);
        ASSERT_TRUE(r.converged);
        it[idx++] = r.iterations;
    }
    std::printf("MGPCG iterations to 1e-6: 32^3 %d, 64^3 %d\n", it[0], it[1]);
    EXPECT_LE(it[1], 1.5 * it[0]);
}

// Boundary smoothing (MultigridParams::boundary_sweeps): extra sweeps over the cells beside
// the walls and the free surface. On a dam-break column and a ball on a floor layer, at two
// resolutions, it cuts the MGPCG iterations to 1e-8 by at least a fifth (about two fifths on the
// column, where the walls meet the surface) and reaches the same
// solution; the V-cycle stays a symmetric preconditioner (z1·r2 = z2·r1), as CG needs.
TEST(Multigrid, BoundarySmoothingCutsIterationsAndKeepsTheSolution) {
    auto column = [](int n) {
        Problem p = liquid_where(n, [](Vec3d x) { return std::max(x.x - 0.41, x.y - 0.77); });
        PoissonSystem A;
        build_poisson(p.labels, p.phi, p.weights, PoissonOptions{}, A);
        return A;
    };
    struct Case {
        const char* name;
        PoissonSystem A;
    };
    const Case cases[] = {{"column 40", column(40)}, {"column 72", column(72)}, {"ball 40", ball_system(40)},
                          {"ball 72", ball_system(72)}};
    for (const Case& c : cases) {
        SCOPED_TRACE(c.name);
        const PoissonSystem& A = c.A;
        ASSERT_TRUE(multigrid_applicable(A));
        std::vector<double> b(A.size());
        for (size_t u = 0; u < b.size(); ++u) b[u] = hash_uniform(9, u, 0) - 0.5;
        int iterations[2];
        std::vector<double> x[2];
        for (int with = 0; with < 2; ++with) {
            MultigridParams mp;
            mp.boundary_sweeps = with ? 3 : 0;
            MultigridPreconditioner mg;
            mg.build(A, mp);
            // 72³ has a colour-split level 0 where the kernels run (its boundary lists hold slots).
            if (A.n.x == 72) EXPECT_EQ(mg.colour_split(), simd_enabled());
            PcgScratch s;
            x[with].assign(A.size(), 0.0);
            const SolveResult r = solve_pcg(A, b, x[with], 1e-8, 5000, s,
                                            [&](std::span<const double> rr, std::span<double> z) { return mg.apply(A, rr, z); });
            ASSERT_TRUE(r.converged);
            iterations[with] = r.iterations;
            if (with) {  // symmetry: z_i = M r_i, then z1·r2 = z2·r1
                std::vector<double> r1(A.size()), r2(A.size()), z1(A.size()), z2(A.size());
                for (size_t u = 0; u < A.size(); ++u) {
                    r1[u] = hash_uniform(10, u, 0) - 0.5;
                    r2[u] = hash_uniform(11, u, 0) - 0.5;
                }
                mg.apply(A, r1, z1);
                mg.apply(A, r2, z2);
                double a12 = 0, a21 = 0, n1 = 0;
                for (size_t u = 0; u < A.size(); ++u) {
                    a12 += z1[u] * r2[u];
                    a21 += z2[u] * r1[u];
                    n1 += z1[u] * r1[u];
                }
                EXPECT_GT(n1, 0.0);
                EXPECT_NEAR(a12, a21, 1e-4 * std::abs(n1));
            }
        }
        std::printf("%s: MGPCG iterations to 1e-8 without / with boundary smoothing: %d / %d\n", c.name, iterations[0],
                    iterations[1]);
        EXPECT_LE(5 * iterations[1], 4 * iterations[0]);
        double d = 0, m = 0;
        for (size_t u = 0; u < A.size(); ++u) {
            d = std::max(d, std::abs(x[0][u] - x[1][u]));
            m = std::max(m, std::abs(x[0][u]));
        }
        EXPECT_LT(d, 1e-6 * m);
    }
}

TEST(Multigrid, ProjectionWithMgpcgIsDivergenceFreeAndDeterministic) {
    std::vector<double> first;
    for (int threads : {1, 2, 4}) {
        ThreadLimit limit(threads);
        Problem p = random_ball(24);
        const double before = max_fluid_divergence(p.vel, p.labels, p.g);
        ProjectParams pp = params(1e-6);
        pp.solver = PressureSolverKind::Mgpcg;
        ProjectScratch s;
        EXPECT_TRUE(project(p.labels, p.phi, p.weights, p.g, pp, s, p.vel).converged);
        EXPECT_LE(max_fluid_divergence(p.vel, p.labels, p.g), 2e-6 * before);
        if (first.empty()) first = s.pressure;
        else EXPECT_EQ(s.pressure, first) << threads << " threads";
    }
}

// The vectorized red-black half sweeps (simd/, on a fine level of at least 2^16 cells, stored
// colour-split) against the scalar ones in natural order: the same products in the same order,
// so the same projection bit for bit.
TEST(Multigrid, VectorizedSmootherGivesBitwiseTheScalarProjection) {
    const bool was = simd_enabled();
    set_simd_enabled(true);
    if (!simd_enabled()) GTEST_SKIP() << "built without the vectorized kernels (FLIPSIM_SIMD=OFF)";
    // 48³ and 49³ cells: level 0 takes the vectorized sweep; an odd row length leaves a padding
    // slot in one colour's rows. 82³, a fine level past the size of a cache and a split level 1.
    // 10 x 128 x 96: rows of five slots per colour, shorter than an AVX2 vector, whose masked
    // loads reach past the last row (the padding after each colour); two levels. Its floor
    // layer is deep (the ball lies beyond its x side), so that the unknowns' box the levels
    // hold (MultigridParams::crop) is past the colour-split size too.
    struct Case {
        Index3 n;
        double dx;
        double floor;
    };
    const Case cases[] = {{{48, 48, 48}, 1.0 / 48, 0.15}, {{49, 49, 49}, 1.0 / 49, 0.15}, {{82, 82, 82}, 1.0 / 82, 0.15},
                          {{10, 128, 96}, 1.0 / 128, 0.7}};
    for (const Case& cs : cases) {
        SCOPED_TRACE("n = " + std::to_string(cs.n.x) + " x " + std::to_string(cs.n.y) + " x " + std::to_string(cs.n.z));
        Problem p = liquid_where(cs.n, cs.dx, [&](Vec3d x) {
            return std::min(length(x - Vec3d(0.5, 0.55, 0.45)) - 0.3, x.y - cs.floor);
        });
        for (int a = 0; a < 3; ++a)
            for (size_t f = 0; f < p.vel[a].count(); ++f) p.vel[a][f] = float(2 * hash_uniform(5, f, a) - 1);
        apply_solid_boundary(p.weights, p.vel);
        MacVelocity ref = p.vel;
        ProjectParams pp = params(1e-6);
        pp.solver = PressureSolverKind::Mgpcg;  // the smoother is the multigrid's
        pp.warm_start = false;                   // a reused scratch solves from zero as well
        ProjectScratch s1;
        set_simd_enabled(false);
        const ProjectStats a = project(p.labels, p.phi, p.weights, p.g, pp, s1, ref);
        EXPECT_TRUE(a.converged);
        EXPECT_GE(s1.multigrid.levels(), cs.n.x > 16 ? 3u : 2u);
        EXPECT_FALSE(s1.multigrid.colour_split());  // the scalar reference: natural order
        auto check = [&](const char* what, ProjectScratch& s2, bool simd) {
            SCOPED_TRACE(what);
            set_simd_enabled(simd);
            MacVelocity v = p.vel;
            const ProjectStats b = project(p.labels, p.phi, p.weights, p.g, pp, s2, v);
            EXPECT_EQ(s2.multigrid.colour_split(), simd);  // the vectorized sweeps run on colour-split storage
            EXPECT_EQ(a.iterations, b.iterations);
            for (int c = 0; c < 3; ++c)
                for (size_t f = 0; f < ref[c].count(); ++f)
                    ASSERT_EQ(ref[c][f], v[c][f]) << "component " << c << ", face " << f;
        };
        const std::vector<std::string> targets = simd_targets();
        for (size_t k = 0; k < targets.size(); ++k) {  // every instruction set this processor runs
            select_simd_target(int(k));
            ProjectScratch s2;
            check(("instruction set " + targets[k]).c_str(), s2, true);
        }
        select_simd_target(-1);
        for (int threads : {1, 3}) {
            ThreadLimit limit(threads);
            ProjectScratch s2;
            check((std::to_string(threads) + " threads").c_str(), s2, true);
        }
        // One hierarchy rebuilt split, natural and split again (its storage reused each time).
        ProjectScratch s3;
        check("reused, split", s3, true);
        check("reused, natural", s3, false);
        check("reused, split again", s3, true);
    }
    set_simd_enabled(was);
}

// The levels stored over the unknowns' bounding box (MultigridParams::crop) against the whole
// grid: the same V-cycle and the same solve, bit for bit, with the vectorized sweeps (colour-split
// levels) and without, while holding only the box. Boxes away from every side (a drop high in a
// large domain, odd sizes), one against the - sides (a dam-break column, the box's + sides in
// the air), one with part-solid faces (level 0 not uniform) and a box the size of the grid.
TEST(Multigrid, TheUnknownsBoxGivesTheWholeGridsBitsAndHoldsOnlyTheBox) {
    const bool was = simd_enabled();
    struct Case {
        const char* name;
        Index3 n;
        int part_solid;  // 1: faces near the ball's centre half open
        double (*phi)(Vec3d);
        double most;  // the box's stored cells at most this share of the grid's
    };
    const Case cases[] = {
        {"drop in 72³", {72, 72, 72}, 0, [](Vec3d x) { return length(x - Vec3d(0.37, 0.61, 0.55)) - 0.12; }, 0.25},
        {"drop in 49 x 57 x 65", {49, 57, 65}, 0, [](Vec3d x) { return length(x - Vec3d(0.52, 0.71, 0.33)) - 0.17; }, 0.5},
        {"column in 64³", {64, 64, 64}, 0, [](Vec3d x) { return std::max(x.x - 0.41, x.y - 0.57); }, 0.6},
        {"drop beside a solid in 60³", {60, 60, 60}, 1, [](Vec3d x) { return length(x - Vec3d(0.45, 0.5, 0.5)) - 0.2; }, 0.5},
        {"ball on a floor in 40³", {40, 40, 40}, 0,
         [](Vec3d x) { return std::min(length(x - Vec3d(0.5, 0.55, 0.45)) - 0.3, x.y - 0.15); }, 1.01},
    };
    for (const Case& cs : cases) {
        SCOPED_TRACE(cs.name);
        Problem p = liquid_where(cs.n, 1.0 / cs.n.y, cs.phi);
        if (cs.part_solid)
            for (int a = 0; a < 3; ++a)
                for (int k = 0; k < p.weights[a].size().z; ++k)
                    for (int j = 0; j < p.weights[a].size().y; ++j)
                        for (int i = 0; i < p.weights[a].size().x; ++i)
                            if (length(Vec3d(i, j, k) * p.g.dx - Vec3d(0.45, 0.5, 0.5)) < 0.08)
                                p.weights[a](i, j, k) *= 0.5f;
        PoissonSystem A;
        build_poisson(p.labels, p.phi, p.weights, PoissonOptions{}, A);
        ASSERT_TRUE(multigrid_applicable(A));
        std::vector<double> r(A.size());
        for (size_t u = 0; u < r.size(); ++u) r[u] = hash_uniform(21, u, 0) - 0.5;
        for (bool simd : {false, true}) {
            set_simd_enabled(simd);
            SCOPED_TRACE(simd_enabled() ? "vectorized" : "scalar");
            std::vector<double> z[2], x[2];
            int iterations[2];
            size_t stored[2];
            for (int crop = 0; crop < 2; ++crop) {
                MultigridParams mp;
                mp.crop = crop == 1;
                MultigridPreconditioner mg;
                mg.build(A, mp);
                stored[crop] = mg.stored_cells();
                z[crop].assign(A.size(), 0.0);
                mg.apply(A, r, z[crop]);
                PcgScratch s;
                x[crop].assign(A.size(), 0.0);
                const SolveResult res = solve_pcg(A, r, x[crop], 1e-8, 5000, s,
                                                  [&](std::span<const double> rr, std::span<double> zz) { return mg.apply(A, rr, zz); });
                ASSERT_TRUE(res.converged);
                iterations[crop] = res.iterations;
            }
            EXPECT_EQ(z[0], z[1]);
            EXPECT_EQ(x[0], x[1]);
            EXPECT_EQ(iterations[0], iterations[1]);
            EXPECT_LE(double(stored[1]), cs.most * double(stored[0]));
            std::printf("%s, %s: %zu of %zu cells stored, %d iterations\n", cs.name, simd_enabled() ? "vectorized" : "scalar",
                        stored[1], stored[0], iterations[1]);
        }
    }
    set_simd_enabled(was);
}

// The parallel idiom (core/parallel.h): loops in a with_team region (split statically) run the
// same chunks as the TBB loops, every chunk exactly once, pass a chunk's exception to the caller,
// finish when no other thread is free, and nest.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <stdexcept>
#include <thread>
#include <vector>

#include <tbb/task_arena.h>

#include "flipsim/core/parallel.h"

namespace flipsim {
namespace {

// A floating-point sum depends on how its terms are grouped: equal bits mean equal chunks.
double chunked_sum(const std::vector<double>& v) {
    return parallel_reduce_chunks(
        v.size(), 1000, 0.0,
        [&](size_t b, size_t e) {
            double s = 0.0;
            for (size_t i = b; i < e; ++i) s += v[i];
            return s;
        },
        [](double a, double b) { return a + b; });
}

uint64_t bits(double d) {
    uint64_t u;
    std::memcpy(&u, &d, sizeof u);
    return u;
}

TEST(Team, LoopsGiveTheTbbLoopsResultsBitForBit) {
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> d(-1e6, 1e6);
    std::vector<double> v(123457);
    for (double& x : v) x = d(rng) * std::pow(10.0, double(rng() % 9));
    const double reference = chunked_sum(v);
    for (int threads : {1, 2, 3, 4}) {
        ThreadLimit limit(threads);
        EXPECT_EQ(bits(chunked_sum(v)), bits(reference)) << threads << " threads, TBB";
        // Many phases in one region, each with the reference's chunks.
        with_team([&] {
            for (int rep = 0; rep < 50; ++rep)
                ASSERT_EQ(bits(chunked_sum(v)), bits(reference)) << threads << " threads, team, phase " << rep;
        });
    }
}

TEST(Team, EveryChunkRunsExactlyOnceInEveryPhase) {
    for (int threads : {2, 3, 5}) {
        // An arena of this many slots, whatever the machine has: teams of 2, 3 and 5 members.
        ThreadLimit limit(threads);
        tbb::task_arena arena(threads);
        arena.execute([&] { with_team([&] {
            // Chunk counts below, at and above the number of members, and one chunk (run inline).
            for (size_t chunks : {size_t(1), size_t(2), size_t(3), size_t(5), size_t(7), size_t(64), size_t(1000)}) {
                for (int rep = 0; rep < 20; ++rep) {
                    std::vector<std::atomic<int>> hits(chunks * 3);
                    parallel_chunks(chunks * 3 - 1, 3, [&](size_t b, size_t e) {
                        for (size_t i = b; i < e; ++i) hits[i].fetch_add(1, std::memory_order_relaxed);
                    });
                    for (size_t i = 0; i + 1 < chunks * 3; ++i)
                        ASSERT_EQ(hits[i].load(), 1) << threads << " threads, " << chunks << " chunks, index " << i;
                    ASSERT_EQ(hits[chunks * 3 - 1].load(), 0);
                }
            }
        }); });
    }
}

TEST(Team, AChunksExceptionReachesTheCallerAndTheNextRegionWorks) {
    ThreadLimit limit(2);
    std::vector<double> v(50000, 1.0);
    for (size_t bad : {size_t(0), size_t(7), size_t(49)}) {  // the leader's part and a helper's
        EXPECT_THROW(with_team([&] {
                         parallel_chunks(v.size(), 1000, [&](size_t b, size_t) {
                             if (b / 1000 == bad) throw std::runtime_error("chunk failed");
                         });
                     }),
                     std::runtime_error);
        double sum = 0.0;
        with_team([&] { sum = chunked_sum(v); });
        EXPECT_EQ(sum, 50000.0);
    }
}

TEST(Team, FinishesWhenNoHelperComes) {
    // The region's leader is a TBB task while the only other thread is busy in another: the
    // helper task waits in the leader's queue, so the leader runs every part itself.
    ThreadLimit limit(2);
    std::vector<double> v(200000);
    for (size_t i = 0; i < v.size(); ++i) v[i] = 1.0 / double(i + 1);
    const double reference = chunked_sum(v);
    std::atomic<bool> finished{false};
    double sum = 0.0, region_s = 0.0;
    parallel_for_each(2, [&](size_t task) {
        if (task == 1) {  // occupies its thread until the region is done (or 5 s pass)
            const auto t0 = std::chrono::steady_clock::now();
            while (!finished.load() && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(5))
                std::this_thread::yield();
            return;
        }
        const auto t0 = std::chrono::steady_clock::now();
        with_team([&] {
            for (int rep = 0; rep < 20; ++rep) sum = chunked_sum(v);
        });
        region_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        finished.store(true);
    }, 1);
    EXPECT_TRUE(finished.load());
    // Milliseconds of work: a leader that waited for its helper would wait out the 5 s.
    EXPECT_LT(region_s, 2.5);
    EXPECT_EQ(bits(sum), bits(reference));
}

// Runs `body`, and ends the test binary after 30 s if it has not returned: a hung team fails
// its test at once rather than at ctest's timeout.
template <class F>
void within_30s(const char* test, F&& body) {
    std::atomic<bool> done{false};
    std::thread watchdog([&] {
        for (int i = 0; i < 600 && !done.load(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
        if (!done.load()) {
            std::fprintf(stderr, "%s: hung\n", test);
            std::abort();
        }
    });
    body();
    done.store(true);
    watchdog.join();
}

TEST(Team, NoChunkRunsAfterItsLoopReturned) {
    // Loops of 2 to 6 chunks one after another, with teams of up to 5: a member that took the
    // next loop's chunk count for this one's would claim parts this loop never had and run them
    // on a dead loop (it did, under TSan, until the loops had a slot per phase parity).
    within_30s("Team.NoChunkRunsAfterItsLoopReturned", [] {
        for (int threads : {2, 3, 4, 5}) {
            ThreadLimit limit(threads);
            tbb::task_arena arena(threads);
            std::atomic<long> current{-1}, late{0}, ran{0};
            arena.execute([&] { with_team([&] {
                for (long loop = 0; loop < 1000; ++loop) {
                    const size_t chunks = size_t(2 + loop % 5);
                    current.store(loop);
                    parallel_chunks(chunks, 1, [&, loop](size_t, size_t) {
                        for (int spin = 0; spin < int(loop % 7) * 50; ++spin) std::atomic_signal_fence(std::memory_order_seq_cst);
                        if (current.load() != loop) late.fetch_add(1);
                        ran.fetch_add(1);
                    });
                    current.store(-1);
                }
            }); });
            EXPECT_EQ(late.load(), 0) << threads << " threads";
            EXPECT_EQ(ran.load(), 1000 / 5 * (2 + 3 + 4 + 5 + 6)) << threads << " threads";
        }
    });
}

TEST(Team, ALoopNestedInAChunkFinishesWithTheRightResult) {
    // A chunk's own loop is a TBB loop, and its wait may run other tasks: never a team's helper,
    // which would wait there for phases that only the leader can publish.
    within_30s("Team.ALoopNestedInAChunkFinishesWithTheRightResult", [] {
        std::vector<double> v(20000);
        for (size_t i = 0; i < v.size(); ++i) v[i] = 1.0 / double(i + 1);
        const double reference = chunked_sum(v);
        for (int threads : {2, 3, 5}) {
            ThreadLimit limit(threads);
            tbb::task_arena arena(threads);
            arena.execute([&] { with_team([&] {
                for (int rep = 0; rep < 100; ++rep) {
                    std::vector<double> sums(8, 0.0);
                    parallel_chunks(sums.size(), 1, [&](size_t b, size_t) { sums[b] = chunked_sum(v); });
                    for (double s : sums) ASSERT_EQ(bits(s), bits(reference)) << threads << " threads, phase " << rep;
                }
            }); });
        }
    });
}

TEST(Team, ARegionInsideARegionUsesTheOuterTeam) {
    ThreadLimit limit(2);
    std::vector<double> v(30000, 0.5);
    double inner = 0.0, outer = 0.0;
    with_team([&] {
        with_team([&] { inner = chunked_sum(v); });
        outer = chunked_sum(v);
    });
    EXPECT_EQ(inner, 15000.0);
    EXPECT_EQ(outer, 15000.0);
}

}  // namespace
}  // namespace flipsim

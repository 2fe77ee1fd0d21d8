/// @file core/parallel.h
/// The one parallel idiom of flipsim (docs/architecture.md §3): loops over fixed-size chunks of an index
/// range or over k-slabs of a grid, via oneTBB. Chunk boundaries depend only on the range and the
/// grain, never on the thread count, so per-chunk partial results combined in chunk order give
/// bitwise identical answers for any number of threads.
///
/// Inside with_team the loops the region's thread calls split their chunks evenly among the
/// threads, a contiguous part each: the same chunks, so the same results.
///
/// Under ThreadSanitizer the chunks run on std::threads instead (detail::run_chunks_tsan):
/// Debian's libtbb is not instrumented, so TSan cannot see its task hand-offs and would report
/// each as a race. The chunks, their bounds and what they touch are the same; each chunk is
/// claimed with a relaxed atomic, so TSan orders no chunk after another and reports any two that
/// touch the same memory.
#pragma once
#include <cstddef>
#include <functional>
#include <memory>
#include <type_traits>
#include <vector>

#include "flipsim/core/sanitizers.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/partitioner.h>

namespace flipsim {

namespace detail {
/// chunk(c) for every c in [0, chunks) on the ThreadLimit's number of std::threads (a nested
/// call, from inside a chunk, starts its own).
void run_chunks_tsan(size_t chunks, const std::function<void(size_t)>& chunk);

/// The threads of the calling thread's task arena.
int arena_threads();
/// Whether the calling thread is in a with_team region (its loops are split statically).
bool static_loops();
/// Sets it for the lifetime of the object (with_team).
class StaticLoops {
  public:
    StaticLoops();
    ~StaticLoops();
    StaticLoops(const StaticLoops&) = delete;
    StaticLoops& operator=(const StaticLoops&) = delete;

  private:
    bool previous_;
};
}  // namespace detail

/// Runs body() with every parallel loop it calls itself (not those nested in a loop's body)
/// split evenly among the threads, one contiguous part each (a task per part, which any thread
/// may take), instead of handed out chunk by chunk. Where a stage is a long series of short dependent loops (the
/// pressure solve at 64³: hundreds of loops of 5–40 µs) this halves what the hand-out costs,
/// and each thread keeps touching the same part of the arrays. The chunks, and so the results,
/// are the same. (It replaced a hand-written team scheduler that no sanitizer could check:
/// 64³ substeps take 0.3-1.8 % longer with oneTBB's partitioner, 3-5 % with its default.)
template <class F>
void with_team(F&& body) {
    detail::StaticLoops region;
    body();
}

/// body(begin, end) over [0, n) in chunks of `grain`.
template <class F>
void parallel_chunks(size_t n, size_t grain, F&& body) {
    if (n == 0) return;
    const size_t chunks = (n + grain - 1) / grain;
#if FLIPSIM_TSAN
    detail::run_chunks_tsan(chunks, [&](size_t c) {
        const size_t b = c * grain;
        body(b, b + grain < n ? b + grain : n);
    });
#else
    auto loop = [&](const tbb::blocked_range<size_t>& r) {
        for (size_t c = r.begin(); c != r.end(); ++c) {
            const size_t b = c * grain;
            const size_t e = b + grain < n ? b + grain : n;
            body(b, e);
        }
    };
    if (detail::static_loops()) {
        // One contiguous part per thread, as tasks any thread may take: oneTBB's
        // static_partitioner pins each part to a thread, so a part whose thread was busy
        // elsewhere (the output thread's work, another caller's loop) waited for it.
        const size_t parts = size_t(detail::arena_threads());
        tbb::parallel_for(tbb::blocked_range<size_t>(0, chunks, (chunks + parts - 1) / parts), loop, tbb::simple_partitioner());
    } else {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, chunks, 1), loop, tbb::simple_partitioner());
    }
#endif
}

/// body(i) for every i in [0, n).
template <class F>
void parallel_for_each(size_t n, F&& body, size_t grain = 4096) {
    parallel_chunks(n, grain, [&](size_t b, size_t e) {
        for (size_t i = b; i < e; ++i) body(i);
    });
}

/// body(j, k) for every row (j, k) of an (ny, nz) set of x-rows; rows are the unit of work.
template <class F>
void parallel_rows(int ny, int nz, F&& body) {
    const size_t rows = size_t(ny) * size_t(nz);
    parallel_chunks(rows, 8, [&](size_t b, size_t e) {
        for (size_t r = b; r < e; ++r) body(int(r % size_t(ny)), int(r / size_t(ny)));
    });
}

/// Deterministic reduction: value(begin, end) per fixed chunk, combined left to right. Up to
/// 256 chunks keep their partials on the stack, so the solver's reductions allocate nothing.
template <class T, class V, class C>
T parallel_reduce_chunks(size_t n, size_t grain, T init, V&& value, C&& combine) {
    if (n == 0) return init;
    const size_t chunks = (n + grain - 1) / grain;
    constexpr size_t kStack = 256;
    T stack[kStack];
    std::unique_ptr<T[]> heap;
    T* partial = stack;
    if (chunks > kStack) {
        heap = std::make_unique<T[]>(chunks);
        partial = heap.get();
    }
    parallel_chunks(n, grain, [&](size_t b, size_t e) { partial[b / grain] = value(b, e); });
    T acc = init;
    for (size_t c = 0; c < chunks; ++c) acc = combine(acc, partial[c]);
    return acc;
}

/// Sum of f(i) over [0, n), deterministic for any thread count.
template <class F>
double parallel_sum(size_t n, F&& f, size_t grain = 8192) {
    return parallel_reduce_chunks(
        n, grain, 0.0,
        [&](size_t b, size_t e) {
            double s = 0.0;
            for (size_t i = b; i < e; ++i) s += f(i);
            return s;
        },
        [](double a, double b) { return a + b; });
}

/// Max of f(i) over [0, n) (order-independent, so exact for any thread count).
template <class F>
double parallel_max(size_t n, F&& f, double init = 0.0, size_t grain = 8192) {
    return parallel_reduce_chunks(
        n, grain, init,
        [&](size_t b, size_t e) {
            double m = init;
            for (size_t i = b; i < e; ++i) {
                const double v = f(i);
                if (v > m) m = v;
            }
            return m;
        },
        [](double a, double b) { return a > b ? a : b; });
}

/// Limits the worker threads for the lifetime of the object (`--threads N`; 0 = all cores).
class ThreadLimit {
  public:
    explicit ThreadLimit(int threads);
    ~ThreadLimit();
    ThreadLimit(const ThreadLimit&) = delete;
    ThreadLimit& operator=(const ThreadLimit&) = delete;

  private:
    void* control_ = nullptr;
    int previous_ = 0;
};

int default_thread_count();

}  // namespace flipsim

#include "flipsim/core/parallel.h"

#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>
#include <thread>

#include <tbb/global_control.h>
#include <tbb/info.h>
#include <tbb/task_arena.h>

#include "flipsim/core/error.h"

namespace flipsim {

namespace {
// The innermost ThreadLimit's count, for run_chunks_tsan (0: all cores).
std::atomic<int> tsan_threads{0};
}  // namespace

ThreadLimit::ThreadLimit(int threads) {
    if (threads > 0) {
        control_ = new tbb::global_control(tbb::global_control::max_allowed_parallelism,
                                           size_t(threads));
        previous_ = tsan_threads.exchange(threads);
    }
}
ThreadLimit::~ThreadLimit() {
    if (control_) tsan_threads.store(previous_);
    delete static_cast<tbb::global_control*>(control_);
}

void detail::run_chunks_tsan(size_t chunks, const std::function<void(size_t)>& chunk) {
    int threads = tsan_threads.load();
    if (threads <= 0) threads = default_thread_count();
    // At least two, so that even a one-core run checks its chunks against each other.
    const size_t workers = std::min(chunks, size_t(std::max(threads, 2)));
    std::atomic<size_t> next{0};
    std::mutex failure_mutex;
    std::exception_ptr failure;
    // Thread start and join order the caller before and after every chunk; between chunks the
    // relaxed counter orders nothing, so TSan checks every pair of chunks.
    auto work = [&] {
        try {
            for (size_t c; (c = next.fetch_add(1, std::memory_order_relaxed)) < chunks;) chunk(c);
        } catch (...) {
            std::lock_guard<std::mutex> lock(failure_mutex);
            if (!failure) failure = std::current_exception();
            next.store(chunks, std::memory_order_relaxed);
        }
    };
    std::vector<std::thread> pool;
    try {
        for (size_t w = 1; w < workers; ++w) pool.emplace_back(work);
    } catch (...) {  // no more threads to be had: those started and this one do the rest
    }
    work();
    for (std::thread& t : pool) t.join();
    if (failure) std::rethrow_exception(failure);
}

namespace detail {
namespace {
thread_local bool static_region = false;  // in a with_team region
}  // namespace
bool static_loops() { return static_region; }
int arena_threads() { return std::max(1, tbb::this_task_arena::max_concurrency()); }
StaticLoops::StaticLoops() : previous_(static_region) { static_region = true; }
StaticLoops::~StaticLoops() { static_region = previous_; }
}  // namespace detail

int default_thread_count() { return tbb::info::default_concurrency(); }

void check_failed(const char* expr, const char* file, int line, const std::string& msg) {
    throw InternalError(std::string("internal check failed: ") + expr + " at " + file + ":" +
                        std::to_string(line) + (msg.empty() ? "" : " (" + msg + ")"));
}

}  // namespace flipsim

#include "flipsim/core/parallel.h"

#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>
#include <thread>

#include <tbb/global_control.h>
#include <tbb/info.h>
#include <tbb/task_arena.h>
#include <tbb/task_group.h>
#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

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

// ---- Teams (with_team) ------------------------------------------------------------------
//
// A phase is published by the leader as one atomic word, the phase number above the bits of the
// parts claimed so far; every member claims parts by compare-and-swap on that word, its own
// part first, and then any part still unclaimed. A part is only ever run by the member whose
// swap claimed it, and the leader waits only for parts that are claimed or that it claims
// itself, so no one waits for a member that has not arrived (TBB promises no thread will).
// The phase's loop is read after the word, in a slot of its own for each parity of the phase
// number (Team::Loop): a member that reads it late, after the leader has moved on, fails its
// swap (the word's phase differs) and reads again. Its fields are release/acquire (free on
// x86), so that a read of a slot the leader rewrote is never followed by a swap that succeeds.

namespace detail {

namespace {
thread_local Team* led_team = nullptr;  // the team this thread leads, outside its phases

/// One step of a wait, the `spins`-th: short waits spin (the steps a team waits for last
/// microseconds); long ones give the core to any other thread that wants it (a member that
/// lost its core to the output thread, say).
inline void wait_step(int spins) {
    if (spins < 4096) {
#if defined(__x86_64__) || defined(__i386__)
        _mm_pause();
#endif
    } else {
        std::this_thread::yield();
    }
}

/// The members a team may have: the threads TBB would use here (the arena and --threads).
int team_members() {
#if FLIPSIM_TSAN
    int threads = tsan_threads.load();
    if (threads <= 0) threads = default_thread_count();
    return std::max(threads, 2);  // as run_chunks_tsan: even one core checks the parts
#else
    const int arena = tbb::this_task_arena::max_concurrency();
    const int limit = int(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism));
    return std::max(1, std::min(arena, limit));
#endif
}
}  // namespace

class Team {
  public:
    static constexpr int kMaxMembers = 32;  // one claim bit per member in the phase word

    explicit Team(int members) : members_(std::min(members, kMaxMembers)) {}
    int members() const { return members_; }

    void phase(size_t chunks, ChunkRange range) {
        ++phase_;
        Loop& loop = loops_[phase_ & 1];
        loop.chunks.store(chunks, std::memory_order_release);
        loop.run.store(range.run, std::memory_order_release);
        loop.ctx.store(range.ctx, std::memory_order_release);
        done_.store(0, std::memory_order_relaxed);
        word_.store(uint64_t(phase_) << 32, std::memory_order_release);
        // The leader runs its parts with no team of its own: a loop nested in a chunk is a TBB loop.
        led_team = nullptr;
        run_parts(phase_, 0);
        led_team = this;
        const uint32_t parts = uint32_t(std::min<size_t>(chunks, size_t(members_)));
        for (int spins = 0; done_.load(std::memory_order_acquire) != parts; ++spins) wait_step(spins);
        if (failed_.load(std::memory_order_acquire)) {
            std::exception_ptr e;
            {
                std::lock_guard<std::mutex> lock(failure_mutex_);
                e = failure_;
                failure_ = nullptr;
            }
            failed_.store(false, std::memory_order_relaxed);
            std::rethrow_exception(e);
        }
    }

    /// A helper: joins each phase from the one it finds until the leader stops the team.
    void help(int member) {
        uint32_t seen = 0;
        for (;;) {
            uint32_t ph;
            for (int spins = 0; (ph = uint32_t(word_.load(std::memory_order_acquire) >> 32)) == seen; ++spins) {
                if (stop_.load(std::memory_order_acquire)) return;
                wait_step(spins);
            }
            seen = ph;
            run_parts(ph, member);
        }
    }

    void stop() { stop_.store(true, std::memory_order_release); }

  private:
    /// Claims and runs parts of phase `ph` until none is left unclaimed (or the phase is over).
    void run_parts(uint32_t ph, int member) {
        uint64_t word = word_.load(std::memory_order_acquire);
        for (;;) {
            if (uint32_t(word >> 32) != ph) return;
            const Loop& loop = loops_[ph & 1];
            const size_t chunks = loop.chunks.load(std::memory_order_acquire);
            const auto run = loop.run.load(std::memory_order_acquire);
            const void* ctx = loop.ctx.load(std::memory_order_acquire);
            const uint32_t parts = uint32_t(std::min<size_t>(chunks, size_t(members_)));
            const uint32_t claimed = uint32_t(word);
            // This member's part, else the first unclaimed one after it.
            uint32_t q = parts;
            for (uint32_t t = 0; t < parts; ++t) {
                const uint32_t c = (uint32_t(member) + t) % parts;
                if (!(claimed & (1u << c))) {
                    q = c;
                    break;
                }
            }
            if (q == parts) return;
            if (!word_.compare_exchange_weak(word, word | (uint64_t(1) << q), std::memory_order_acq_rel,
                                             std::memory_order_acquire))
                continue;  // word reloaded: another claim, or the next phase
            try {
                run(ctx, size_t(q) * chunks / parts, size_t(q + 1) * chunks / parts);
            } catch (...) {
                std::lock_guard<std::mutex> lock(failure_mutex_);
                if (!failure_) failure_ = std::current_exception();
                failed_.store(true, std::memory_order_release);
            }
            done_.fetch_add(1, std::memory_order_release);
            word = word_.load(std::memory_order_acquire);
        }
    }

    const int members_;
    uint32_t phase_ = 0;  // the leader's
    alignas(64) std::atomic<uint64_t> word_{0};
    alignas(64) std::atomic<uint32_t> done_{0};
    /// The loop of each phase, in two slots by the phase's parity. The leader writes the next
    /// phase's loop as soon as this one is done, before it publishes that phase: a member still
    /// seeing this phase in the word must not read the next loop (with more chunks it would find
    /// parts to claim that this phase never had, claim them on this phase's word and run them
    /// on a dead loop). In its own slot it reads this phase's loop; the leader overwrites that
    /// only for the phase after next, once the word has moved on and any claim on it fails.
    struct Loop {
        std::atomic<size_t> chunks{0};
        std::atomic<void (*)(const void*, size_t, size_t)> run{nullptr};
        std::atomic<const void*> ctx{nullptr};
    };
    alignas(64) Loop loops_[2];
    std::atomic<bool> stop_{false};
    std::atomic<bool> failed_{false};
    std::mutex failure_mutex_;
    std::exception_ptr failure_;
};

Team* current_team() { return led_team; }

void team_phase(Team& team, size_t chunks, ChunkRange range) { team.phase(chunks, range); }

void run_team_region(const void* ctx, void (*body)(const void*)) {
    const int members = team_members();
    if (led_team || members < 2) {  // already leading one, or no thread to share with
        body(ctx);
        return;
    }
    Team team(members);
    // The helpers are tasks (std::threads under TSan, which does not see TBB's hand-offs); one
    // that starts only after the region has ended finds the team stopped and returns. Finish
    // exists before the first starts, so a failure to start one still stops and waits for the rest.
#if FLIPSIM_TSAN
    std::vector<std::thread> helpers;
#else
    tbb::task_group helpers;
#endif
    struct Finish {  // also when body() throws: the helpers reference the team
        Team& team;
#if FLIPSIM_TSAN
        std::vector<std::thread>& helpers;
        ~Finish() {
            led_team = nullptr;
            team.stop();
            for (std::thread& t : helpers) t.join();
        }
#else
        tbb::task_group& helpers;
        ~Finish() {
            led_team = nullptr;
            team.stop();
            helpers.wait();  // runs any helper not yet started: it returns at once
        }
#endif
    } finish{team, helpers};
#if FLIPSIM_TSAN
    for (int m = 1; m < team.members(); ++m) helpers.emplace_back([&team, m] { team.help(m); });
#else
    // In the leader's own arena, where a TBB worker that has just finished the last loop is
    // still looking for work: it takes a helper in ~2 µs, where a team arena of their own cost
    // ~180 µs a region before a worker moved there. Each helper runs isolated, so that the wait
    // of a loop nested in one of its parts never takes another member's helper task.
    for (int m = 1; m < team.members(); ++m)
        helpers.run([&team, m] { tbb::this_task_arena::isolate([&team, m] { team.help(m); }); });
#endif
    led_team = &team;
#if FLIPSIM_TSAN
    body(ctx);
#else
    // Isolated too: a loop nested in one of the leader's parts waits for its own chunks only,
    // never picking up a helper task of this team (which would wait for phases that only this
    // thread can publish).
    tbb::this_task_arena::isolate([ctx, body] { body(ctx); });
#endif
}

}  // namespace detail

int default_thread_count() { return tbb::info::default_concurrency(); }

void check_failed(const char* expr, const char* file, int line, const std::string& msg) {
    throw InternalError(std::string("internal check failed: ") + expr + " at " + file + ":" +
                        std::to_string(line) + (msg.empty() ? "" : " (" + msg + ")"));
}

}  // namespace flipsim

/// @file runner/output_queue.h
/// A run's per-frame outputs (particle PLY, surface, VDB, preview, stats.csv, checkpoints)
/// written by one background thread while the next frame simulates. Jobs run one at a time in
/// the order given, so files are still complete (atomic renames) and in order; at most one job
/// is in flight, so one frame's snapshot is the extra memory. A job's error (a WriteError: disk
/// full) is rethrown on the simulating thread at the next submit() or flush().
#pragma once
#include <functional>
#include <future>

namespace flipsim::runner {

class OutputQueue {
  public:
    /// background = false runs every job at once in submit() (`flipsim run --sync-output`).
    explicit OutputQueue(bool background) : background_(background) {}
    ~OutputQueue();
    OutputQueue(const OutputQueue&) = delete;
    OutputQueue& operator=(const OutputQueue&) = delete;

    /// Waits for the job in flight (rethrowing its error), then starts this one.
    void submit(std::function<void()> job);
    /// Waits for the job in flight; rethrows its error.
    void flush();

  private:
    bool background_;
    std::future<void> inflight_;
};

}  // namespace flipsim::runner

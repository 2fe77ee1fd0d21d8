#include "runner/output_queue.h"

namespace flipsim::runner {

OutputQueue::~OutputQueue() {
    // An error still pending here lost to another one already on its way out.
    if (inflight_.valid()) inflight_.wait();
}

void OutputQueue::submit(std::function<void()> job) {
    flush();
    if (!background_) {
        job();
        return;
    }
    inflight_ = std::async(std::launch::async, std::move(job));
}

void OutputQueue::flush() {
    if (inflight_.valid()) inflight_.get();
}

}  // namespace flipsim::runner

#include "flipsim/core/parallel.h"

#include <tbb/global_control.h>
#include <tbb/info.h>

#include "flipsim/core/error.h"

namespace flipsim {

ThreadLimit::ThreadLimit(int threads) {
    if (threads > 0)
        control_ = new tbb::global_control(tbb::global_control::max_allowed_parallelism,
                                           size_t(threads));
}
ThreadLimit::~ThreadLimit() { delete static_cast<tbb::global_control*>(control_); }

int default_thread_count() { return tbb::info::default_concurrency(); }

void check_failed(const char* expr, const char* file, int line, const std::string& msg) {
    throw InternalError(std::string("internal check failed: ") + expr + " at " + file + ":" +
                        std::to_string(line) + (msg.empty() ? "" : " (" + msg + ")"));
}

}  // namespace flipsim

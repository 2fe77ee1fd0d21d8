/// @file runner/progress.h
/// A one-line progress bar on stderr; silent when stderr is not a terminal or with --quiet.
#pragma once
#include <chrono>
#include <cstddef>

namespace flipsim::runner {

class Progress {
  public:
    Progress(int total_frames, bool enabled);
    void update(int frame, int substeps, size_t particles);  ///< substeps < 0: not shown
    void finish();
    bool enabled() const { return enabled_; }

  private:
    int total_;
    bool enabled_;
    std::chrono::steady_clock::time_point start_;
};

}  // namespace flipsim::runner

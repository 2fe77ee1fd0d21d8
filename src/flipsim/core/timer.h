/// @file core/timer.h
/// Wall time per solver stage (docs/architecture.md §3). Timings are data handed to the CLI and the
/// benchmark, never log lines.
#pragma once
#include <array>
#include <chrono>
#include <string_view>

namespace flipsim {

enum class Stage : int {
    Binning, P2G, Labels, LevelSet, Save, Forces, Boundary, Pressure, Extrapolate, G2P, Advect,
    PushOut, Density, Output, Sources, Viscosity, Count
};
inline constexpr int kStageCount = int(Stage::Count);
/// The stages stats.csv has had from the start, in its `ms_` block; later stages (Sources)
/// and Viscosity) have their columns after all the others, so that no column moves.
inline constexpr int kFirstStatsStages = int(Stage::Output) + 1;

/// The stage's name as used in stats.csv (`ms_<name>`) and in the benchmark table.
std::string_view stage_name(Stage s);

struct StageTimes {
    std::array<double, kStageCount> ms{};
    double& operator[](Stage s) { return ms[size_t(s)]; }
    double operator[](Stage s) const { return ms[size_t(s)]; }
    StageTimes& operator+=(const StageTimes& o) {
        for (size_t i = 0; i < ms.size(); ++i) ms[i] += o.ms[i];
        return *this;
    }
    double total() const {
        double t = 0;
        for (double v : ms) t += v;
        return t;
    }
};

/// Adds the time since the previous lap to the named stage.
class StageClock {
  public:
    explicit StageClock(StageTimes& t) : times_(t), last_(std::chrono::steady_clock::now()) {}
    void lap(Stage s) {
        const auto now = std::chrono::steady_clock::now();
        times_[s] += std::chrono::duration<double, std::milli>(now - last_).count();
        last_ = now;
    }

  private:
    StageTimes& times_;
    std::chrono::steady_clock::time_point last_;
};

}  // namespace flipsim

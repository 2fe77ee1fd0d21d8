#include "runner/progress.h"

#include <cstdio>
#include <string>

#include <unistd.h>

namespace flipsim::runner {

static std::string clock_text(double s) {
    if (!(s >= 0) || s > 1e7) return "--:--";
    const long t = long(s + 0.5);
    char b[32];
    if (t >= 3600) std::snprintf(b, sizeof b, "%ld:%02ld:%02ld", t / 3600, (t / 60) % 60, t % 60);
    else std::snprintf(b, sizeof b, "%02ld:%02ld", t / 60, t % 60);
    return b;
}

Progress::Progress(int total, bool enabled)
    : total_(total), enabled_(enabled && isatty(STDERR_FILENO)), start_(std::chrono::steady_clock::now()) {}

void Progress::update(int frame, int substeps, size_t particles) {
    if (!enabled_) return;
    const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    const double eta = frame > 0 ? el / frame * (total_ - frame) : -1;
    const int width = 24;
    const int fill = total_ > 0 ? frame * width / total_ : width;
    std::string bar(size_t(fill), '#');
    bar.resize(size_t(width), '.');
    const std::string steps = substeps >= 0 ? "  substeps " + std::to_string(substeps) : "";
    std::fprintf(stderr, "\r[%s] frame %d/%d%s  particles %zu  elapsed %s  ETA %s ",
                 bar.c_str(), frame, total_, steps.c_str(), particles, clock_text(el).c_str(),
                 clock_text(eta).c_str());
    std::fflush(stderr);
}

void Progress::finish() {
    if (enabled_) std::fprintf(stderr, "\n");
}

}  // namespace flipsim::runner

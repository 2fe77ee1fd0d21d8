#include "flipsim/simd/simd.h"

#include <atomic>
#include <cstdlib>
#include <cstring>

#if FLIPSIM_HAVE_HWY
#include <hwy/targets.h>
#endif

namespace flipsim {

namespace {
bool from_environment() {
#if FLIPSIM_HAVE_HWY
    const char* v = std::getenv("FLIPSIM_SIMD");
    return !(v && (std::strcmp(v, "0") == 0 || std::strcmp(v, "off") == 0 || std::strcmp(v, "OFF") == 0));
#else
    return false;
#endif
}
std::atomic<bool>& flag() {
    static std::atomic<bool> on{from_environment()};
    return on;
}
}  // namespace

bool simd_enabled() { return flag().load(std::memory_order_relaxed); }

void set_simd_enabled(bool on) {
#if FLIPSIM_HAVE_HWY
    flag().store(on, std::memory_order_relaxed);
#else
    (void)on;
#endif
}

const char* simd_target() {
#if FLIPSIM_HAVE_HWY
    // Highway 1.0.3 has no DispatchedTarget(): the first of the supported and compiled
    // targets is the one HWY_DYNAMIC_DISPATCH picks.
    if (simd_enabled()) {
        const auto targets = hwy::SupportedAndGeneratedTargets();
        if (!targets.empty()) return hwy::TargetName(targets[0]);
    }
#endif
    return "scalar";
}

}  // namespace flipsim

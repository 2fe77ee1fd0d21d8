#include "flipsim/simd/simd.h"

#include <atomic>
#include <cctype>
#include <cstdlib>
#include <cstring>
#include <string>

#if FLIPSIM_HAVE_HWY
#include <hwy/targets.h>
#endif

namespace flipsim {

namespace {
/// a and b spell the same word, ignoring case.
bool same_word(const std::string& a, const char* b) {
    if (a.size() != std::strlen(b)) return false;
    for (size_t i = 0; i < a.size(); ++i)
        if (std::tolower(static_cast<unsigned char>(a[i])) != std::tolower(static_cast<unsigned char>(b[i]))) return false;
    return true;
}
bool from_environment() {
#if FLIPSIM_HAVE_HWY
    const char* v = std::getenv("FLIPSIM_SIMD");
    return !(v && (same_word("0", v) || same_word("off", v)));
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

std::vector<std::string> simd_targets() {
    std::vector<std::string> names;
#if FLIPSIM_HAVE_HWY
    for (const int64_t t : hwy::SupportedAndGeneratedTargets()) names.emplace_back(hwy::TargetName(t));
#endif
    return names;
}

void select_simd_target(int k) {
#if FLIPSIM_HAVE_HWY
    hwy::SetSupportedTargetsForTest(0);  // the real set first, to index it
    const auto targets = hwy::SupportedAndGeneratedTargets();
    if (k >= 0 && size_t(k) < targets.size()) hwy::SetSupportedTargetsForTest(targets[size_t(k)]);
    // The dispatch tables pick their target again on the next call.
    hwy::GetChosenTarget().Update(hwy::SupportedTargets());
#else
    (void)k;
#endif
}

std::string apply_simd_environment() {
    const char* v = std::getenv("FLIPSIM_SIMD");
    if (!v || !*v) return "";
    for (const char* word : {"0", "off", "1", "on"})
        if (same_word(word, v)) return "";  // from_environment() reads these
    const std::vector<std::string> targets = simd_targets();
    for (size_t k = 0; k < targets.size(); ++k)
        if (same_word(targets[k], v)) {
            select_simd_target(int(k));
            return "";
        }
    std::string known;
    for (const std::string& t : targets) known += ", " + t;
    return std::string("FLIPSIM_SIMD=") + v + ": expected 0, off, 1, on" +
           (targets.empty() ? std::string(" (this build has no vectorized kernels)")
                            : " or an instruction set this processor runs" + known);
}

}  // namespace flipsim

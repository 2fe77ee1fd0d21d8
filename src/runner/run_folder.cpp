#include "runner/run_folder.h"

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>

#include <tbb/parallel_for.h>

#include "runner/progress.h"

#include "flipsim/core/error.h"
#include "io/scene_json.h"

namespace flipsim::runner {

namespace fs = std::filesystem;

void check_run_folder(const std::string& dir) {
    std::error_code ec;
    if (!fs::is_directory(dir, ec)) throw InputError(dir, "", "no such folder; expected the output folder of a flipsim run");
    const std::string scene = (fs::path(dir) / "scene.json").string();
    if (!fs::exists(scene, ec))
        throw InputError(scene, "", "missing; expected the output folder of a flipsim run (it writes scene.json)");
}

Scene load_run_scene(const std::string& dir, const std::vector<std::string>& sets,
                     const std::vector<std::string>& allowed, const std::string& command) {
    check_run_folder(dir);
    std::vector<io::Override> ov;
    std::string list;
    for (const std::string& a : allowed) list += (list.empty() ? "" : " and ") + a + (a.back() == '.' ? "*" : "");
    for (const std::string& s : sets) {
        io::Override x = io::parse_override(s);
        bool ok = false;
        for (const std::string& a : allowed) ok = ok || (a.back() == '.' ? x.path.rfind(a, 0) == 0 : x.path == a);
        if (!ok)
            throw InputError("--set", x.path, command + " changes only " + list + " (it does not simulate again); got '" + s + "'");
        ov.push_back(std::move(x));
    }
    return io::load_scene_file((fs::path(dir) / "scene.json").string(), ov);
}

std::pair<int, int> parse_frames(const std::string& text, int last) {
    if (text.empty()) return {0, last};
    auto bad = [&](const std::string& why) -> std::pair<int, int> {
        throw InputError("--frames", "", "expected A:B with 0 <= A <= B <= " + std::to_string(last) + " (the run's last frame), got '" + text + "': " + why);
    };
    auto num = [&](const std::string& s, int def) {
        if (s.empty()) return def;
        size_t used = 0;
        int v = 0;
        try {
            v = std::stoi(s, &used);
        } catch (const std::exception&) {
            bad("'" + s + "' is not an integer");
        }
        if (used != s.size()) bad("'" + s + "' is not an integer");
        return v;
    };
    const size_t colon = text.find(':');
    const int a = num(text.substr(0, colon), 0);
    const int b = colon == std::string::npos ? a : num(text.substr(colon + 1), last);
    if (a < 0 || b > last || a > b) bad("out of range");
    return {a, b};
}

int for_each_frame(int first, int last, int side_by_side, bool quiet, const std::string& title,
                   const std::string& summary, const std::function<size_t(int)>& one_frame) {
    const int count = last - first + 1;
    std::vector<std::string> errors(static_cast<size_t>(count));
    std::vector<char> bad_input(size_t(count), 0);
    std::atomic<int> done{0};
    std::mutex bar_mutex;
    Progress bar(count, !quiet);
    if (!quiet && !bar.enabled()) std::fprintf(stderr, "flipsim: %s: frames %d to %d\n", title.c_str(), first, last);
    auto run = [&](int n) {
        try {
            const size_t particles = one_frame(first + n);
            const int k = ++done;
            std::lock_guard<std::mutex> lock(bar_mutex);
            bar.update(k, -1, particles);
        } catch (const InputError& e) {
            errors[size_t(n)] = e.what();
            bad_input[size_t(n)] = 1;
        } catch (const std::exception& e) {
            errors[size_t(n)] = std::string("internal error: ") + e.what();
        }
    };
    for (int b = 0; b < count; b += std::max(side_by_side, 1))
        tbb::parallel_for(b, std::min(count, b + std::max(side_by_side, 1)), 1, run);
    bar.finish();
    // Bad input (a missing or broken frame) is exit 2 unless something else failed too.
    int failed = 0, code = 0;
    bool internal = false;
    for (int n = 0; n < count; ++n)
        if (!errors[size_t(n)].empty()) {
            std::fprintf(stderr, "flipsim: frame %d: %s\n", first + n, errors[size_t(n)].c_str());
            ++failed;
            internal = internal || !bad_input[size_t(n)];
            code = internal ? 1 : 2;
        }
    if (!quiet) std::fprintf(stderr, "flipsim: %d of %d frames %s\n", count - failed, count, summary.c_str());
    return code;
}

double available_memory() {
    std::ifstream in("/proc/meminfo");
    std::string key;
    double kib = 0;
    while (in >> key >> kib) {
        if (key == "MemAvailable:") return kib * 1024.0;
        in.ignore(1 << 12, '\n');
    }
    return 4.0 * 1024 * 1024 * 1024;
}

}  // namespace flipsim::runner

// Without libFuzzer: runs a fuzz target once on every file of the folders given (the seed
// corpus, crash reproducers), so the ordinary and the sanitizer builds replay them as tests.
//   replay_<target> [--max-seconds S] PATH...
// Each input is timed; with --max-seconds, one that takes longer fails the replay: a reader's
// time must follow the size of what it is given (a few KB in milliseconds), not the counts
// inside it. The slowest input is printed either way.
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

int main(int argc, char** argv) {
    namespace fs = std::filesystem;
    using Clock = std::chrono::steady_clock;
    double max_seconds = -1, slowest = 0;
    std::string slowest_name;
    int n = 0, too_slow = 0;
    for (int a = 1; a < argc; ++a) {
        if (std::string(argv[a]) == "--max-seconds" && a + 1 < argc) {
            max_seconds = std::atof(argv[++a]);
            continue;
        }
        std::vector<fs::path> files;
        if (fs::is_directory(argv[a])) {
            for (const auto& e : fs::directory_iterator(argv[a])) files.push_back(e.path());
        } else {
            files.emplace_back(argv[a]);
        }
        std::sort(files.begin(), files.end());
        for (const fs::path& f : files) {
            std::ifstream in(f, std::ios::binary);
            std::ostringstream s;
            s << in.rdbuf();
            const std::string bytes = s.str();
            const Clock::time_point t0 = Clock::now();
            LLVMFuzzerTestOneInput(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
            const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
            if (secs > slowest) slowest = secs, slowest_name = f.string();
            if (max_seconds >= 0 && secs > max_seconds) {
                std::fprintf(stderr, "%s (%zu bytes): %.3f s, more than the %.3g s a reader may take\n", f.c_str(), bytes.size(), secs,
                             max_seconds);
                ++too_slow;
            }
            ++n;
        }
    }
    std::printf("replayed %d inputs; the slowest took %.4f s (%s)\n", n, slowest, slowest_name.c_str());
    return n > 0 && too_slow == 0 ? 0 : 1;
}

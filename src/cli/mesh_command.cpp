/// `flipsim mesh OUT_DIR`: rebuilds surface/ and vdb/ from a finished run's particle frames
/// with other surface settings, in parallel over frames, without simulating.
#include <algorithm>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>

#include <tbb/parallel_for.h>

#include "cli/commands.h"
#include "cli/guarded.h"
#include "cli/progress.h"
#include "flipsim/core/error.h"
#include "flipsim/core/parallel.h"
#include "flipsim/sim/memory_estimate.h"
#include "io/output.h"
#include "io/ply.h"
#include "io/scene_json.h"
#include "surface/frame_outputs.h"

namespace flipsim::cli {

namespace {

namespace fs = std::filesystem;

/// "A:B", "A:", ":B" or "A" (inclusive) within [0, last].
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

/// MemAvailable from /proc/meminfo (bytes); 4 GiB where it cannot be read.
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

}  // namespace

int mesh_command(const MeshOptions& o) {
    return guarded([&] {
        const std::string scene_path = (fs::path(o.out_dir) / "scene.json").string();
        std::error_code ec;
        if (!fs::is_directory(o.out_dir, ec))
            throw InputError(o.out_dir, "", "no such folder; expected the output folder of a flipsim run");
        if (!fs::exists(scene_path, ec))
            throw InputError(scene_path, "", "missing; expected the output folder of a flipsim run (it writes scene.json)");
        std::vector<io::Override> ov;
        for (const std::string& s : o.sets) {
            io::Override x = io::parse_override(s);
            if (x.path.rfind("output.surface.", 0) != 0 && x.path != "output.vdb")
                throw InputError("--set", x.path, "flipsim mesh changes only output.surface.* and output.vdb "
                                                  "(it does not simulate again); got '" + s + "'");
            ov.push_back(std::move(x));
        }
        const Scene scene = io::load_scene_file(scene_path, ov);
        if (!scene.output.particles)
            throw InputError(scene_path, "/output/particles", "the run saved no particle frames (output.particles was false), "
                             "and flipsim mesh builds surfaces from them; run again with output.particles true");
        if (!scene.output.surface.enabled && !scene.output.vdb)
            throw InputError("--set", "", "nothing to build: output.surface.enabled and output.vdb are both false");
        const auto [first, last] = parse_frames(o.frames, scene.output.frames);

        ThreadLimit limit(o.threads);
        if (scene.output.surface.enabled) io::prepare_output_dir((fs::path(o.out_dir) / "surface").string());
        if (scene.output.vdb) io::prepare_output_dir((fs::path(o.out_dir) / "vdb").string());
        // Frames run side by side as far as memory allows (each holds its particles and its
        // surface voxels); each frame's own stages are parallel too (TBB nests them).
        const MemoryEstimate est = estimate_memory(scene);
        const double per_frame = est.surface_bytes + 60.0 * double(est.particles);
        const int side_by_side = int(std::clamp(0.5 * available_memory() / std::max(per_frame, 1.0), 1.0, 1e6));
        const int count = last - first + 1;
        std::vector<std::string> errors(static_cast<size_t>(count));
        std::vector<char> bad_input(size_t(count), 0);
        std::atomic<int> done{0};
        std::mutex bar_mutex;
        Progress bar(count, !o.quiet);
        if (!o.quiet && !bar.enabled())
            std::fprintf(stderr, "flipsim: mesh %s: frames %d to %d\n", o.out_dir.c_str(), first, last);
        auto one_frame = [&](int n) {
            const int frame = first + n;
            try {
                const std::string ply = (fs::path(o.out_dir) / io::particle_frame_name(frame)).string();
                if (!fs::exists(ply)) throw InputError(ply, "", "missing particle frame");
                const Particles p = io::read_particles_ply(ply);
                // Keep the simulation's velocity when the old VDB has it; else average the particles'.
                surface::CellVelocity v;
                const std::string vdb = (fs::path(o.out_dir) / surface::vdb_frame_name(frame)).string();
                if (scene.output.vdb && !surface::read_vdb_velocity(vdb, scene.grid(), v))
                    v = surface::cell_velocity_from_particles(p, scene.grid());
                // A mesh of the other format would pass for this one's.
                if (scene.output.surface.enabled) {
                    const MeshFormat other = scene.output.surface.format == MeshFormat::Ply ? MeshFormat::Obj : MeshFormat::Ply;
                    std::error_code e2;
                    fs::remove(fs::path(o.out_dir) / surface::surface_frame_name(frame, other), e2);
                }
                surface::write_surface_frame(o.out_dir, p, scene, frame, scene.output.vdb ? &v : nullptr);
                const int k = ++done;
                std::lock_guard<std::mutex> lock(bar_mutex);
                bar.update(k, -1, p.size());
            } catch (const InputError& e) {
                errors[size_t(n)] = e.what();
                bad_input[size_t(n)] = 1;
            } catch (const std::exception& e) {
                errors[size_t(n)] = std::string("internal error: ") + e.what();
            }
        };
        for (int b = 0; b < count; b += side_by_side)
            tbb::parallel_for(b, std::min(count, b + side_by_side), 1, one_frame);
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
        if (!o.quiet)
            std::fprintf(stderr, "flipsim: mesh: %d of %d frames rebuilt in %s\n", count - failed, count, o.out_dir.c_str());
        return code;
    });
}

}  // namespace flipsim::cli

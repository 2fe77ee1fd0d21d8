/// `flipsim whitewater OUT_DIR`: makes whitewater/ of a finished run from its VDBs, with the
/// run's output.whitewater settings or others (--set), frame after frame (each goes on from the
/// one before), without simulating; the same files `flipsim run` writes with it enabled.
#include <cstdio>
#include <filesystem>

#include "cli/commands.h"
#include "cli/guarded.h"
#include "flipsim/core/error.h"
#include "io/output.h"
#include "runner/run_folder.h"
#include "whitewater/whitewater_files.h"

namespace flipsim::cli {

namespace fs = std::filesystem;

int whitewater_command(const WhitewaterOptions& o) {
    return guarded([&] {
        const std::string scene_path = (fs::path(o.out_dir) / "scene.json").string();
        Scene scene = runner::load_run_scene(o.out_dir, o.sets, {"output.whitewater."}, "flipsim whitewater");
        if (!scene.output.vdb)
            throw InputError(scene_path, "/output/vdb", "the run wrote no VDBs (output.vdb was false), and whitewater is made "
                                                        "from their velocity and surface; run again with output.vdb true");
        scene.output.whitewater.enabled = true;
        const auto [first, last] = runner::parse_frames(o.frames, scene.output.frames);
        io::prepare_output_dir((fs::path(o.out_dir) / "whitewater").string());
        whitewater::FrameStepper stepper(o.out_dir, scene, std::max(first - 1, 0));
        whitewater::Counts c;
        if (first == 0) c = stepper.write_first();
        while (stepper.frame() < last) {
            c = stepper.step();
            if (!o.quiet)
                std::fprintf(stderr, "\rflipsim whitewater: frame %d of %d: %zu spray, %zu foam, %zu bubbles   ", stepper.frame(), last,
                             c.spray, c.foam, c.bubbles);
        }
        if (!o.quiet)
            std::fprintf(stderr, "\nflipsim: whitewater of frames %d to %d in %s (frame %d: %zu spray, %zu foam, %zu bubbles)\n", first,
                         last, (fs::path(o.out_dir) / "whitewater").c_str(), last, c.spray, c.foam, c.bubbles);
        return 0;
    });
}

}  // namespace flipsim::cli

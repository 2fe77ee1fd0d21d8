/// @file flipsim/run.h
/// A whole run as `flipsim run` does it, for programs that drive flipsim: reading scenes, and
/// run(), the frame loop with its outputs (particle and surface frames, VDBs, previews, stats.csv,
/// bodies.csv, checkpoints), the background writer, resume, the guards and stop handling. The
/// CLI is a flag parser over these (src/cli/run_command.cpp). Implemented by the flipsim_runner
/// library (src/runner), which links the file formats, surfaces and previews; the solver core
/// (flipsim/sim/simulation.h) needs none of them.
#pragma once
#include <atomic>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "flipsim/core/error.h"
#include "flipsim/sim/scene.h"
#include "flipsim/sim/simulation.h"

namespace flipsim {

/// The library's version ("0.1.0").
const char* version();

/// Reads a scene file (JSON: docs/scene_format.md). `overrides` are "KEY=VALUE" as `flipsim run
/// --set` takes them ("solver.flip_ratio=0.6", "liquids.0.velocity=[1,0,0]"). Bad input throws
/// InputError naming the file, the place in it and what was expected.
Scene load_scene(const std::filesystem::path& path, const std::vector<std::string>& overrides = {});
/// The same from JSON text; `name` stands for the file in messages.
Scene scene_from_json(const std::string& text, const std::string& name = "scene.json",
                      const std::vector<std::string>& overrides = {});
/// The built-in dam break (`flipsim run` without a scene file).
Scene default_scene(const std::vector<std::string>& overrides = {});
/// The scene as JSON with every key (what a run writes to OUT/scene.json); it reads back as the
/// same scene.
std::string scene_to_json(const Scene& scene);

/// run()'s exit codes, as `flipsim run`'s.
enum RunExit : int {
    kRunDone = 0,
    kRunFailed = 1,    ///< a guard or a failed write stopped it (said on stderr; checkpointed where it could be)
    kRunBadInput = 2,  ///< the CLI's code for an InputError (run() throws those)
    kRunStopped = 3,   ///< stopped on request (a signal, on_frame, `stop`), the last whole frame checkpointed
};

struct RunOptions {
    std::filesystem::path out;  ///< the output folder; empty: out/<scene name>
    int frames = -1;            ///< frames to reach; -1: the scene's output.frames
    int threads = 0;            ///< worker threads; 0: all cores
    /// Continue the run in `out` from its newest checkpoint (the scene must be the one the run
    /// wrote to out/scene.json: the checkpoint refuses another).
    bool resume = false;
    bool quiet = true;         ///< nothing on stderr but errors (the CLI shows progress unless -q)
    bool force = false;        ///< skip the memory and disk checks
    bool sync_output = false;  ///< write each frame's files before simulating the next
    /// SIGINT and SIGTERM stop the run within a substep (the last whole frame checkpointed, exit
    /// 3); a second one ends the program at once. For programs that own no other handler.
    bool handle_signals = false;
    /// Names the scene in messages (its file; empty: the scene's name).
    std::string scene_file;
    /// Called after each frame (from frame 1), its files queued: (frame, its stats). Returning
    /// false stops the run there, that frame checkpointed (exit 3).
    std::function<bool(int, const FrameStats&)> on_frame;
    /// Set to true (any thread) to stop the run within a substep, as a signal does.
    const std::atomic<bool>* stop = nullptr;
};

/// Simulates `scene` into options.out and returns a RunExit code. Everything is checked before
/// the first byte is written: bad input (the scene, an unwritable folder, not enough memory or
/// disk without `force`, a checkpoint of another scene) throws InputError.
int run(const Scene& scene, const RunOptions& options = {});

}  // namespace flipsim

/// @file runner/run_folder.h
/// What the commands that work on a finished run's folder share (`flipsim mesh`, `render`):
/// its checks, its scene with a restricted set of overrides, --frames, and the loop over frames.
#pragma once
#include <cstddef>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "flipsim/sim/scene.h"

namespace flipsim::runner {

/// Throws InputError unless `dir` is a folder holding scene.json (`flipsim run` writes it).
void check_run_folder(const std::string& dir);
/// The run's scene.json with --set overrides whose key starts with one of `allowed` (a prefix
/// such as "output.surface." or a whole key such as "output.vdb"); `command` names the caller
/// in the message for any other key.
Scene load_run_scene(const std::string& dir, const std::vector<std::string>& sets,
                     const std::vector<std::string>& allowed, const std::string& command);
/// "A:B", "A:", ":B" or "A" (inclusive) within [0, last]; empty: all.
std::pair<int, int> parse_frames(const std::string& text, int last);
/// Calls one_frame(frame) for every frame in [first, last], up to `side_by_side` at once,
/// with the progress bar (one_frame returns the particle count it shows). A frame that throws
/// is reported on stderr ("flipsim: frame N: ...") and the others still run. Returns the exit
/// code: 0, 2 when only bad input (InputError) failed, 1 otherwise. `title` heads the line
/// printed without a terminal; `summary` ends the "N of M frames" line.
int for_each_frame(int first, int last, int side_by_side, bool quiet, const std::string& title,
                   const std::string& summary, const std::function<size_t(int)>& one_frame);
/// MemAvailable from /proc/meminfo (bytes); 4 GiB where it cannot be read.
double available_memory();

}  // namespace flipsim::runner

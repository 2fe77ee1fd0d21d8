/// @file render/preview_outputs.h
/// The preview files of a run, the same for `flipsim run` and `flipsim render`:
/// preview/frame_NNNN.png per frame (written atomically) and preview.mp4 from them (ffmpeg).
#pragma once
#include <string>

#include "render/preview.h"

namespace flipsim::render {

/// Renders the frame at t = frame / fps and writes preview/frame_NNNN.png into out_dir (whose
/// preview/ folder must exist). Throws std::runtime_error on a write failure.
void write_preview_frame(const std::string& out_dir, const PreviewRenderer& renderer, const PreviewContent& content,
                         int frame, double fps);

/// Assembles out_dir/preview.mp4 (H.264, yuv420p, `fps`) from preview/frame_0000.png to
/// frame_<last>.png, through a temporary file and a rename. Returns an empty string on
/// success, else one warning line: a frame missing or of another size than frame 0 (the old
/// movie is then left as it was), ffmpeg missing or failing. The PNGs stay either way.
std::string make_movie(const std::string& out_dir, double fps, int last_frame);

}  // namespace flipsim::render

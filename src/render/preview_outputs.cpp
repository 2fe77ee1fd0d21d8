#include "render/preview_outputs.h"

#include <cstdio>
#include <filesystem>

#include "io/output.h"
#include "io/process.h"

namespace flipsim::render {

namespace fs = std::filesystem;

void write_preview_frame(const std::string& out_dir, const PreviewRenderer& renderer, const PreviewContent& content,
                         int frame, double fps) {
    const Image img = renderer.render(content, frame / fps);
    io::write_file_atomic((fs::path(out_dir) / preview_frame_name(frame)).string(), encode_png(img));
}

std::string make_movie(const std::string& out_dir, double fps, int last_frame) {
    const fs::path dir(out_dir);
    const std::string movie = (dir / "preview.mp4").string();
    // One movie of one size from every frame, or none: ffmpeg would stop at a gap.
    int w0 = 0, h0 = 0;
    for (int k = 0; k <= last_frame; ++k) {
        const std::string png = (dir / preview_frame_name(k)).string();
        int w = 0, h = 0;
        if (!png_size(png, w, h))
            return movie + " not made: " + png + " is missing or not a PNG (render every frame first: flipsim render " + out_dir + ")";
        if (k == 0) { w0 = w; h0 = h; }
        else if (w != w0 || h != h0)
            return movie + " not made: " + png + " is " + std::to_string(w) + "x" + std::to_string(h) + ", frame 0 is " +
                   std::to_string(w0) + "x" + std::to_string(h0) + " (render every frame with the same settings)";
    }
    const std::string ffmpeg = io::find_program("ffmpeg");
    if (ffmpeg.empty())
        return "ffmpeg not found, so no " + movie + " was made; the frames are in " + (dir / "preview").string() +
               " (Debian: apt install ffmpeg)";
    const std::string tmp = movie + ".tmp";
    char rate[32];
    std::snprintf(rate, sizeof rate, "%.9g", fps);
    const std::string pattern = (dir / "preview" / "frame_%04d.png").string();
    // yuv420p needs even sizes: pad odd ones by a pixel.
    std::string err;
    const int status = io::run_program({ffmpeg, "-y", "-nostdin", "-loglevel", "error", "-framerate", rate, "-start_number", "0",
                                        "-i", pattern, "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", "libx264",
                                        "-pix_fmt", "yuv420p", "-crf", "20", "-movflags", "+faststart", "-f", "mp4", tmp},
                                       nullptr, &err);
    if (status != 0) {
        std::error_code ec;
        fs::remove(tmp, ec);
        const std::string why = err.substr(0, err.find('\n'));
        return (status == 127 ? "cannot start " + ffmpeg : "ffmpeg failed (" + (why.empty() ? "exit status " + std::to_string(status) : why) + ")") +
               ", so no " + movie + " was made; the frames are in " + (dir / "preview").string();
    }
    try {
        io::rename_into_place(tmp, movie);
    } catch (const std::exception& e) {
        return e.what();
    }
    return "";
}

}  // namespace flipsim::render

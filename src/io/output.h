/// @file io/output.h
/// Output folder handling: every file is written to `<name>.tmp` and renamed, so an interrupted
/// run never leaves a half-written file; stats.csv is rewritten whole after each frame.
#pragma once
#include <string>
#include <vector>

#include "flipsim/sim/simulation.h"

namespace flipsim::io {

/// Creates the folder (and parents) and checks it is writable; throws InputError otherwise.
void prepare_output_dir(const std::string& dir);

/// Writes bytes to path atomically (temporary file + rename); throws std::runtime_error.
void write_file_atomic(const std::string& path, const std::string& bytes);

/// stats.csv: header plus one row per frame. Columns are a contract (README, docs/outputs.md).
class StatsCsv {
  public:
    StatsCsv();
    void add(const FrameStats& f);
    const std::string& text() const { return text_; }
    static std::string header();

  private:
    std::string text_;
};

/// "particles/frame_0012.ply"
std::string particle_frame_name(int frame);

}  // namespace flipsim::io

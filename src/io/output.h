/// @file io/output.h
/// Output folder handling: every file is written to `<name>.tmp` and renamed, so an interrupted
/// run never leaves a half-written file; stats.csv is rewritten whole after each frame.
#pragma once
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "flipsim/sim/simulation.h"

namespace flipsim::io {

/// Creates the folder (and parents) and checks it is writable; throws InputError otherwise.
void prepare_output_dir(const std::string& dir);

/// Writes bytes to path atomically (temporary file + rename); throws std::runtime_error.
void write_file_atomic(const std::string& path, const std::string& bytes);

/// A file written in pieces and put in place as write_file_atomic does (`path.tmp`, renamed by
/// commit()), so a large output streams from its source instead of being encoded whole in
/// memory first. Without commit() (an exception on the way) the .tmp is removed. Failures
/// throw WriteError naming `path` and the reason (a full disk, a size limit).
class AtomicFile {
  public:
    explicit AtomicFile(std::string path);
    ~AtomicFile();
    AtomicFile(const AtomicFile&) = delete;
    AtomicFile& operator=(const AtomicFile&) = delete;
    void write(const char* data, size_t n);
    void commit();

  private:
    [[noreturn]] void fail(int why);
    std::string path_, tmp_;
    std::FILE* f_ = nullptr;
};
/// The second half of an atomic write whose bytes some library wrote to `tmp`: renames it to
/// `path`, or removes it and throws std::runtime_error.
void rename_into_place(const std::string& tmp, const std::string& path);

/// stats.csv: header plus one row per frame. Columns are a contract (README, docs/outputs.md).
class StatsCsv {
  public:
    StatsCsv();
    /// Goes on from an earlier text (a resumed run): throws InputError unless its header is
    /// this version's.
    explicit StatsCsv(std::string text, const std::string& where);
    void add(const FrameStats& f);
    const std::string& text() const { return text_; }
    static std::string header();

  private:
    std::string text_;
};

/// bodies.csv (rigid bodies, one row per body per frame): the header
/// frame,time,body,x,y,z,qw,qx,qy,qz,vx,vy,vz,wx,wy,wz (SI: m, m/s, rad/s; body = the obstacle's
/// index), and a frame's rows.
std::string bodies_csv_header();
std::string bodies_csv_rows(int frame, double time, const std::vector<BodyRow>& bodies);
/// Reads bodies.csv back: each frame's rows (exactly the states written: the values are printed
/// to round-trip). Throws InputError naming the file and line unless it is one.
std::map<int, std::vector<BodyRow>> read_bodies_csv(const std::string& path);

/// "<folder>/frame_0012.<ext>": the name of every per-frame file.
std::string frame_file_name(const std::string& folder, int frame, const std::string& ext);
/// "particles/frame_0012.ply"
std::string particle_frame_name(int frame);
/// "particles/frame_0012.ply" or "particles/frame_0012.vdb"
std::string particle_frame_name(int frame, ParticleFormat format);

}  // namespace flipsim::io

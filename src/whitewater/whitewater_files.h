/// @file whitewater/whitewater_files.h
/// Whitewater as files: whitewater/frame_NNNN.ply (binary little-endian PLY: float x y z vx vy
/// vz, uchar type (0 spray, 1 foam, 2 bubble), float life), and the frames' fields read from
/// what the run wrote (vdb/frame_NNNN.vdb: the velocity "v" and the tracked surface
/// "surface_tracked", or without it the "surface" level set at the cell centres). `flipsim run`
/// and `flipsim whitewater` both go through FrameStepper, so they write the same bytes.
#pragma once
#include <istream>
#include <string>

#include "whitewater/whitewater.h"

namespace flipsim::whitewater {

std::string frame_name(int frame);  ///< "whitewater/frame_0012.ply"
std::string encode_ply(const Diffuse& d, const std::string& comment);
/// Reads a file encode_ply wrote; InputError naming the file otherwise.
Diffuse read_ply(const std::string& path);
Diffuse read_ply(std::istream& in, const std::string& path);

/// Frame k's fields from out_dir/vdb/frame_k.vdb; InputError naming the file when it is
/// missing or lacks the grids.
Fields read_fields(const std::string& out_dir, const Scene& scene, int frame);

/// Steps the diffuse particles frame by frame through a run folder's frames.
class FrameStepper {
  public:
    /// Starts at frame `frame`, whose VDB must exist: from nothing at frame 0, else from
    /// whitewater/frame_NNNN.ply of that frame (InputError when it is missing, unless
    /// `missing_is_empty`: then from nothing there too, as a run resumed with whitewater newly
    /// enabled starts it).
    FrameStepper(std::string out_dir, const Scene& scene, int frame, bool missing_is_empty = false);
    /// Frame 0's file (no particles yet); only when starting at 0.
    Counts write_first() const;
    /// Advances to the next frame (its VDB written), writes its file and returns its counts.
    Counts step();
    int frame() const { return frame_; }
    const Diffuse& particles() const { return diffuse_; }
    /// Positions and types as the preview takes them (render::PreviewContent).
    void for_preview(std::vector<std::array<float, 3>>& positions, std::vector<uint8_t>& types) const;

  private:
    std::string out_;
    const Scene& scene_;
    int frame_;
    Fields fields_;
    Diffuse diffuse_;
};

}  // namespace flipsim::whitewater

/// @file io/checkpoint.h
/// Checkpoints: checkpoint/frame_NNNN.ckpt, the solver's whole state at the end of a frame
/// (SimulationState), the scene it belongs to and stats.csv up to that frame, so that
/// `flipsim run --resume OUT_DIR` continues bit for bit. A little-endian binary file:
///   "FLIPSIM CHECKPOINT\n", u32 version, then length-prefixed sections (the scene's key, the
///   stats text, the state's numbers and arrays), then an FNV-1a 64 checksum of all of it.
/// Written atomically like every output; a file that is cut short or altered fails its
/// checksum and is refused.
#pragma once
#include <string>
#include <vector>

#include "flipsim/sim/simulation.h"

namespace flipsim::io {

/// Version 2 added the particles' APIC affine channels (a count, 0 or 9, then the arrays, after
/// the pressure history), version 3 their attributes (a mask, the arrays, the next id), version
/// 4 the rigid bodies (a count, then each body's obstacle index and state), version 5 the narrow
/// band (a flag, then the cells' band bits and the carried face velocity), version 6 the volume
/// the tracked surface holds and whether it is still the sources' own (a double and a byte,
/// last); files of older
/// versions, which have none, still read.
inline constexpr uint32_t kCheckpointVersion = 6;

struct Checkpoint {
    SimulationState state;
    std::string scene_key;  ///< checkpoint_scene_key of the scene that wrote it
    std::string stats_csv;  ///< stats.csv as it was after this frame's row
    std::string bodies_csv; ///< bodies.csv likewise (version 4; empty without rigid bodies)
    /// The format version read (a version 1 file writes back as version 1); new ones are current.
    uint32_t version = kCheckpointVersion;
};

/// What must match to resume: the resolved scene without the outputs (only output.fps, which
/// sets the frame times, counts) and without solver.runaway, so a resumed run may go on for
/// more frames, write other outputs or answer a guard differently, but not simulate
/// something else.
std::string checkpoint_scene_key(const Scene& scene);

std::string encode_checkpoint(const Checkpoint& c);
/// The same bytes written to `path` as they are encoded (atomically, as write_file_atomic;
/// WriteError on failure), without a copy of the whole state in memory.
void write_checkpoint_file(const std::string& path, const Checkpoint& c);
/// The checksum a checkpoint ends with: FNV-1a 64 of all the bytes before it.
uint64_t checkpoint_checksum(const char* bytes, size_t n);
/// Throws InputError naming the file: not a checkpoint, another version, cut short or altered.
Checkpoint read_checkpoint(const std::string& path);
/// The same for a checkpoint's bytes already in memory; `path` names it in messages.
Checkpoint decode_checkpoint(const std::string& bytes, const std::string& path);

/// "checkpoint/frame_0012.ckpt"
std::string checkpoint_name(int frame);
/// The frames of the checkpoints in out_dir/checkpoint/, ascending.
std::vector<int> checkpoint_frames(const std::string& out_dir);

}  // namespace flipsim::io

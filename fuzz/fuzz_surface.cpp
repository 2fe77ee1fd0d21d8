// libFuzzer target: the surface-mesh readers (surface/mesh_file.h) that `flipsim render` uses on
// a run's surface/frame_NNNN.{ply,obj}; built once per format, FLIPSIM_FUZZ_EXT choosing the
// reader. What a reader accepts has valid indices, and writes back to a file that reads back
// to the same mesh.
#include <sstream>
#include <string>

#include "flipsim/core/error.h"
#include "surface/mesh_file.h"

using namespace flipsim;

namespace {
const bool kPly = std::string(FLIPSIM_FUZZ_EXT) == ".ply";
surface::SurfaceMesh read(const std::string& bytes) {
    std::istringstream in(bytes);
    return kPly ? surface::read_mesh_ply(in, "fuzz.ply") : surface::read_mesh_obj(in, "fuzz.obj");
}
std::string encode(const surface::SurfaceMesh& m) { return kPly ? surface::encode_mesh_ply(m) : surface::encode_mesh_obj(m); }
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    try {
        const surface::SurfaceMesh m = read(std::string(reinterpret_cast<const char*>(data), size));
        for (const auto& t : m.triangles)
            for (uint32_t v : t)
                if (v >= m.positions.size()) __builtin_trap();
        const std::string once = encode(m);
        if (encode(read(once)) != once) __builtin_trap();
    } catch (const InputError&) {
    }
    return 0;
}

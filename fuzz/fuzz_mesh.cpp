// libFuzzer target: a mesh reader (io/mesh_io.h) and the mesh checks after it; built once per
// format, FLIPSIM_FUZZ_EXT (".obj", ".ply", ".stl") choosing the reader.
#include <string>

#include "flipsim/core/error.h"
#include "io/mesh_io.h"

using namespace flipsim;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    try {
        const TriangleMesh m = io::parse_mesh(std::string("fuzz") + FLIPSIM_FUZZ_EXT, std::string(reinterpret_cast<const char*>(data), size));
        (void)io::mesh_warnings(std::string("fuzz") + FLIPSIM_FUZZ_EXT, inspect_mesh(m));
        for (const auto& t : m.triangles)
            for (uint32_t v : t)
                if (v >= m.vertices.size()) __builtin_trap();  // the reader promises valid indices
    } catch (const InputError&) {
    }
    return 0;
}

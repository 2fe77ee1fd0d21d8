// libFuzzer target: a mesh reader (io/mesh_io.h) and the mesh checks after it; built once per
// format, FLIPSIM_FUZZ_EXT (".obj", ".ply", ".stl") choosing the reader.
#include "flipsim/core/error.h"
#include "fuzz/fuzz_file.h"
#include "io/mesh_io.h"

using namespace flipsim;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    try {
        const TriangleMesh m = io::read_mesh(fuzz_input_file(data, size, FLIPSIM_FUZZ_EXT));
        (void)io::mesh_warnings(std::string("fuzz") + FLIPSIM_FUZZ_EXT, inspect_mesh(m));
        for (const auto& t : m.triangles)
            for (uint32_t v : t)
                if (v >= m.vertices.size()) __builtin_trap();  // the reader promises valid indices
    } catch (const InputError&) {
    }
    return 0;
}

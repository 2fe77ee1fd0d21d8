// libFuzzer target: the STL mesh reader (io/mesh_io.h) and the mesh checks after it.
#include "flipsim/core/error.h"
#include "fuzz/fuzz_file.h"
#include "io/mesh_io.h"

using namespace flipsim;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    try {
        const TriangleMesh m = io::read_mesh(fuzz_input_file(data, size, ".stl"));
        (void)io::mesh_warnings("fuzz.stl", inspect_mesh(m));
        for (const auto& t : m.triangles)
            for (uint32_t v : t)
                if (v >= m.vertices.size()) __builtin_trap();  // the reader promises valid indices
    } catch (const InputError&) {
    }
    return 0;
}

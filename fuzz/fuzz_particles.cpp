// libFuzzer target: the particle-frame reader (io/ply.h). What it accepts it must write back
// byte for byte.
#include "flipsim/core/error.h"
#include "fuzz/fuzz_file.h"
#include "io/ply.h"

using namespace flipsim;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    try {
        const Particles p = io::read_particles_ply(fuzz_input_file(data, size, ".ply"));
        const std::string again = io::encode_particles_ply(p, "", p.affine_enabled());
        const Particles q = io::read_particles_ply(fuzz_input_file(reinterpret_cast<const uint8_t*>(again.data()), again.size(), ".ply"));
        if (io::encode_particles_ply(q, "", q.affine_enabled()) != again) __builtin_trap();
    } catch (const InputError&) {
    }
    return 0;
}

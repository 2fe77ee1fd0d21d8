// libFuzzer target: the particle-frame reader (io/ply.h). What it accepts it must write back
// byte for byte.
#include <sstream>

#include "flipsim/core/error.h"
#include "io/ply.h"

using namespace flipsim;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    try {
        std::istringstream in(std::string(reinterpret_cast<const char*>(data), size));
        const Particles p = io::read_particles_ply(in, "fuzz.ply");
        const std::string again = io::encode_particles_ply(p, "", p.affine_enabled(), p.attributes());
        std::istringstream in_again(again);
        const Particles q = io::read_particles_ply(in_again, "fuzz.ply");
        if (io::encode_particles_ply(q, "", q.affine_enabled(), q.attributes()) != again) __builtin_trap();
    } catch (const InputError&) {
    }
    return 0;
}

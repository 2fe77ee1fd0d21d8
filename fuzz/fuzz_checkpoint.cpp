// libFuzzer target: the checkpoint reader (io/checkpoint.h). What it accepts it must write
// back byte for byte.
#include "flipsim/core/error.h"
#include "io/checkpoint.h"

using namespace flipsim;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    try {
        const io::Checkpoint c = io::decode_checkpoint(std::string(reinterpret_cast<const char*>(data), size), "fuzz.ckpt");
        const std::string again = io::encode_checkpoint(c);
        if (again.size() != size || again.compare(0, size, reinterpret_cast<const char*>(data), size) != 0) __builtin_trap();
    } catch (const InputError&) {
    }
    return 0;
}

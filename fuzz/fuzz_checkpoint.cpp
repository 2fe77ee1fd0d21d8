// libFuzzer target: the checkpoint reader (io/checkpoint.h). What it accepts it must write
// back byte for byte. Every other input has its checksum made right before it is read (odd
// input sizes are taken as they are), so the fuzzer reaches the sections behind the checksum
// instead of being stopped by it: a corrupt file that a checksum happens to match must still be
// refused, not crash.
#include <cstring>
#include <string>

#include "flipsim/core/error.h"
#include "io/checkpoint.h"

using namespace flipsim;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    std::string bytes(reinterpret_cast<const char*>(data), size);
    if (size >= 8 && size % 2 == 0) {
        const uint64_t sum = io::checkpoint_checksum(bytes.data(), size - 8);
        std::memcpy(bytes.data() + size - 8, &sum, 8);
    }
    try {
        const io::Checkpoint c = io::decode_checkpoint(bytes, "fuzz.ckpt");
        if (io::encode_checkpoint(c) != bytes) __builtin_trap();
    } catch (const InputError&) {
    }
    return 0;
}

// libFuzzer target: the whitewater reader (whitewater/whitewater_files.h) that `flipsim render`
// and `flipsim whitewater --frames A:B` use on a run's whitewater/frame_NNNN.ply. What it
// accepts has valid types and writes back to the same bytes.
#include <sstream>
#include <string>

#include "flipsim/core/error.h"
#include "whitewater/whitewater_files.h"

using namespace flipsim;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    try {
        std::istringstream in(std::string(reinterpret_cast<const char*>(data), size));
        const whitewater::Diffuse d = whitewater::read_ply(in, "fuzz.ply");
        for (uint8_t t : d.type)
            if (t > whitewater::kBubble) __builtin_trap();
        const std::string once = whitewater::encode_ply(d, "");
        std::istringstream again(once);
        if (whitewater::encode_ply(whitewater::read_ply(again, "again.ply"), "") != once) __builtin_trap();
    } catch (const InputError&) {
    }
    return 0;
}

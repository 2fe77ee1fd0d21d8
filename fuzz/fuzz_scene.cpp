// libFuzzer target: the scene parser, JSON and --set overrides. The input is a scene file,
// optionally followed by a line "--set" and one KEY=VALUE override per line. A scene that
// parses must also write itself back (scene_to_json) and read back to the same text.
#include <cstdint>
#include <string>
#include <vector>

#include "flipsim/core/error.h"
#include "io/scene_json.h"

using namespace flipsim;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    std::string text(reinterpret_cast<const char*>(data), size);
    std::vector<io::Override> overrides;
    const size_t cut = text.find("\n--set\n");
    if (cut != std::string::npos) {
        size_t at = cut + 7;
        while (at < text.size()) {
            const size_t end = std::min(text.find('\n', at), text.size());
            try {
                overrides.push_back(io::parse_override(text.substr(at, end - at)));
            } catch (const InputError&) {
            }
            at = end + 1;
        }
        text.resize(cut);
    }
    try {
        const Scene s = io::parse_scene(text, "fuzz.json", overrides);
        const std::string once = io::scene_to_json(s);
        bool meshes = false;  // a mesh path need not exist where the round trip reads it
        for (const LiquidSource& l : s.liquids) meshes = meshes || l.shape.kind == ShapeKind::Mesh;
        for (const Obstacle& o : s.obstacles) meshes = meshes || o.shape.kind == ShapeKind::Mesh;
        if (!meshes && io::scene_to_json(io::parse_scene(once, "fuzz.json", {})) != once) __builtin_trap();
    } catch (const InputError&) {
    }
    return 0;
}

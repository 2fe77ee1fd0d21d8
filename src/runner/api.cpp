// Scenes for programs that drive flipsim (flipsim/run.h): io/scene_json.h behind the public names.
#include <cstdio>

#include "flipsim/run.h"
#include "io/scene_json.h"

#ifndef FLIPSIM_VERSION
#define FLIPSIM_VERSION "unknown"
#endif

namespace flipsim {

const char* version() { return FLIPSIM_VERSION; }

namespace {
std::vector<io::Override> parse_overrides(const std::vector<std::string>& overrides) {
    std::vector<io::Override> o;
    for (const auto& s : overrides) o.push_back(io::parse_override(s));
    return o;
}
}  // namespace

Scene load_scene(const std::filesystem::path& path, const std::vector<std::string>& overrides) {
    return io::load_scene_file(path.string(), parse_overrides(overrides));
}

Scene scene_from_json(const std::string& text, const std::string& name, const std::vector<std::string>& overrides) {
    // The scene's name is the file's stem, as for a file.
    const std::string stem = std::filesystem::path(name).stem().string();
    return io::parse_scene(text, name, parse_overrides(overrides), stem.empty() ? Scene::kDefaultName : stem);
}

Scene default_scene(const std::vector<std::string>& overrides) { return io::default_scene(parse_overrides(overrides)); }

std::string scene_to_json(const Scene& scene) { return io::scene_to_json(scene); }

}  // namespace flipsim

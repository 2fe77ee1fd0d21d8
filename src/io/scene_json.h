/// @file io/scene_json.h
/// Scene files (JSON, docs/scene_format.md) to and from flipsim::Scene. Every error is an
/// InputError naming the file and the JSON pointer of the offending value (or line:column for
/// syntax errors); unknown keys are errors with a "did you mean" hint.
#pragma once
#include <string>
#include <vector>

#include "flipsim/sim/scene.h"

namespace flipsim::io {

/// One `--set KEY=VALUE` override: dotted path, value read as JSON where it parses, else string.
struct Override {
    std::string path;
    std::string value;
};
Override parse_override(const std::string& arg);  ///< "a.b=1" -> {"a.b", "1"}; throws InputError

/// Reads and validates a scene file. `display_name` is the file name used in messages.
Scene load_scene_file(const std::string& path, const std::vector<Override>& overrides = {});

/// Parses scene JSON text (the built-in default uses "" as text and gets every default).
Scene parse_scene(const std::string& text, const std::string& file,
                  const std::vector<Override>& overrides = {}, const std::string& default_name = Scene::kDefaultName);

/// The built-in default scene with overrides applied (validated like a file).
Scene default_scene(const std::vector<Override>& overrides = {});

/// The fully resolved scene (every default filled in) as pretty JSON text; parse_scene of it
/// gives back the same Scene.
std::string scene_to_json(const Scene& s);

}  // namespace flipsim::io

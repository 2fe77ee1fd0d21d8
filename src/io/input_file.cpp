#include "io/input_file.h"

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "flipsim/core/error.h"

namespace flipsim::io {

std::string read_input_file(const std::string& path, const std::string& kind) {
    namespace fs = std::filesystem;
    std::error_code ec;
    const std::string what = "cannot read " + kind + " file: ";
    if (!fs::exists(path, ec)) throw InputError(path, "", what + "no such file");
    if (fs::is_directory(path, ec)) throw InputError(path, "", what + "it is a directory");
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(path, "", what + "permission denied or unreadable");
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

std::string cannot_open(const char* what) {
    const int why = errno;
    std::string m = std::string("cannot open ") + what;
    return why != 0 ? m + ": " + std::strerror(why) : m;
}

}  // namespace flipsim::io

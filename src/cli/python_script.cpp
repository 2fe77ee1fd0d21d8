#include "cli/python_script.h"

#include <unistd.h>

#include <cstdlib>
#include <stdexcept>

#include "cli/guarded.h"
#include "io/process.h"

namespace flipsim::cli {

std::string run_python_script(const char* script, const std::vector<std::string>& args, const std::string& command,
                              const std::string& what) {
    std::string python;
    if (const char* env = std::getenv("FLIPSIM_PYTHON"); env && *env)
        python = std::string(env).find('/') == std::string::npos ? io::find_program(env) : env;
    else if (::access("/usr/bin/python3", X_OK) == 0) python = "/usr/bin/python3";
    else python = io::find_program("python3");
    const std::string hint = command + " needs Python 3 with matplotlib (Debian: apt install python3-matplotlib; "
                                       "or set FLIPSIM_PYTHON to a python3 that has it)";
    if (python.empty()) throw MissingProgram("no python3 found: " + hint);
    std::vector<std::string> argv = {python, "-c", script};
    argv.insert(argv.end(), args.begin(), args.end());
    std::string out, err;
    const int status = io::run_program(argv, &out, &err);
    if (status == 127) throw MissingProgram("cannot start " + python + ": " + hint);
    if (status == 3) throw MissingProgram(python + " has no matplotlib (" + err.substr(0, err.find('\n')) + "): " + hint);
    if (status != 0) throw std::runtime_error(what + " failed (exit status " + std::to_string(status) + "): " + err);
    return out;
}

}  // namespace flipsim::cli

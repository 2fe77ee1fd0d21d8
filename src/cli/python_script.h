/// @file cli/python_script.h
/// Running a matplotlib script built into the binary (`flipsim plot`, `flipsim sweep --plot`):
/// Debian's /usr/bin/python3 (which has Debian's matplotlib), or FLIPSIM_PYTHON (a path, or a
/// name looked up on PATH), else python3 on PATH.
#pragma once
#include <string>
#include <vector>

namespace flipsim::cli {

/// Runs `python -c script args...` and returns its stdout. The script exits 3 without
/// matplotlib. A missing or unstartable Python, or no matplotlib, throws MissingProgram with a
/// hint that names `command`; another failure std::runtime_error naming `what`.
std::string run_python_script(const char* script, const std::vector<std::string>& args, const std::string& command,
                              const std::string& what);

}  // namespace flipsim::cli

/// @file io/process.h
/// Running the outside programs flipsim drives (ffmpeg for the movie, Python for the plots).
#pragma once
#include <string>
#include <vector>

namespace flipsim::io {

/// Path of an executable found on PATH, or "".
std::string find_program(const std::string& name);

/// Runs argv[0] (a path) with the arguments, stdin from /dev/null and stdout discarded unless
/// `out` is given; waits. Returns the exit status, 127 when the program cannot be started, or
/// 128 + the signal that ended it. `out` and `err` (when given) receive its stdout and stderr.
int run_program(const std::vector<std::string>& argv, std::string* out = nullptr, std::string* err = nullptr);

}  // namespace flipsim::io

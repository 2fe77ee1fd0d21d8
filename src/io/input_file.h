/// @file io/input_file.h
/// Reading a user's input file whole, with the one message per failure the CLI promises.
#pragma once
#include <string>

namespace flipsim::io {

/// The file's bytes. `kind` names it in errors ("scene", "mesh"): an InputError says
/// "cannot read <kind> file: no such file" (or: it is a directory / permission denied).
std::string read_input_file(const std::string& path, const std::string& kind);

/// The message for a stream that just failed to open: "cannot open <what>: <the OS's reason>"
/// (errno, which libstdc++'s filebuf leaves as open(2) set it). Call it first thing after the
/// failed open: `what` is a literal so that nothing allocates before errno is read.
std::string cannot_open(const char* what);

}  // namespace flipsim::io

/// @file cli/guarded.h
/// Maps exceptions to the CLI's exit codes with one clear message on stderr.
#pragma once
#include <cstdio>
#include <exception>
#include <stdexcept>

#include "flipsim/core/error.h"

namespace flipsim::cli {

/// A program flipsim needs is not installed (Python with matplotlib for `flipsim plot`): not
/// the user's input and not a bug, so exit 1 with the message alone.
struct MissingProgram : RunFault {
    using RunFault::RunFault;
};

/// Runs f (which returns an exit code): InputError -> 2, any other exception -> 1.
template <class F>
int guarded(F&& f) {
    try {
        return f();
    } catch (const InputError& e) {
        std::fprintf(stderr, "flipsim: %s\n", e.what());
        return 2;
    } catch (const RunFault& e) {  // a guard, a failed write, a missing program
        std::fprintf(stderr, "flipsim: %s\n", e.what());
        return 1;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "flipsim: internal error: %s\n", e.what());
        return 1;
    }
}

}  // namespace flipsim::cli

/// @file core/error.h
/// Two kinds of failure (docs/architecture.md §5): InputError is the user's fault and names the file, the
/// place and what was expected; FLIPSIM_CHECK guards internal invariants and is always on.
#pragma once
#include <stdexcept>
#include <string>

namespace flipsim {

/// Bad user input. `where` is "line:column", a JSON pointer ("/solver/cfl") or empty.
struct InputError : std::runtime_error {
    InputError(std::string file_, std::string where_, std::string what_)
        : std::runtime_error(format(file_, where_, what_)), file(std::move(file_)),
          where(std::move(where_)), detail(std::move(what_)) {}
    std::string file, where, detail;

    static std::string format(const std::string& f, const std::string& w, const std::string& d) {
        std::string s = f;
        if (!w.empty()) s += (s.empty() ? "" : ":") + w;
        return s.empty() ? d : s + ": " + d;
    }
};

/// A fault during a run that is neither bad input nor a bug (exit code 1, its message alone).
struct RunFault : std::runtime_error {
    using std::runtime_error::runtime_error;
};

/// A run that went wrong: a non-finite value, a pressure solve that did not converge, a flow
/// faster than max_substeps allow, particles outside the domain. Says where: the frame being
/// simulated, the substep in it (from 1) and the stage.
struct GuardError : RunFault {
    GuardError(int frame_, int substep_, std::string stage_, const std::string& what_)
        : RunFault("frame " + std::to_string(frame_) + ", substep " + std::to_string(substep_) + ", stage " +
                             stage_ + ": " + what_),
          frame(frame_), substep(substep_), stage(std::move(stage_)) {}
    int frame, substep;
    std::string stage;
};

/// An output file that could not be written: a full disk, a file size limit, a folder removed
/// under the run. The message names the file and the system's reason.
struct WriteError : RunFault {
    using RunFault::RunFault;
};

/// A broken internal invariant (a bug, not the user's fault).
struct InternalError : std::logic_error {
    using std::logic_error::logic_error;
};

[[noreturn]] void check_failed(const char* expr, const char* file, int line, const std::string& msg);

}  // namespace flipsim

#define FLIPSIM_CHECK(cond, msg)                                                 \
    do {                                                                         \
        if (!(cond)) ::flipsim::check_failed(#cond, __FILE__, __LINE__, (msg));  \
    } while (0)

#ifndef NDEBUG
#define FLIPSIM_DCHECK(cond) FLIPSIM_CHECK(cond, "")
#else
#define FLIPSIM_DCHECK(cond) ((void)0)
#endif

/// @file runner/sweep.h
/// Parameter sweeps (`flipsim sweep`, docs/sweeps.md): one run folder per combination of the
/// varied values, `jobs.txt` (one `flipsim run` command a line, for any job engine),
/// `manifest.csv` (each run's status), GNU parallel to run them on one machine, a Slurm job
/// array for a cluster, and `summary.csv` of their last stats.csv rows. Nothing here runs a
/// simulation in-process: each run is a `flipsim run` process, so a sweep is as deterministic,
/// resumable and interruptible as its runs, and later job engines (MPI launchers included)
/// only need the jobs file.
#pragma once
#include <string>
#include <vector>

#include "flipsim/core/error.h"

namespace flipsim::sweep {

/// GNU parallel (or another program a sweep needs) is not installed: exit 1 with the message.
struct ProgramMissing : RunFault {
    using RunFault::RunFault;
};

/// `--vary KEY=V1,V2,...`: the values split at top-level commas (not inside [], {} or "..."),
/// each taken as `--set` takes a value (JSON where it parses, else text).
struct Vary {
    std::string key;
    std::vector<std::string> values;
};
/// Parses one --vary argument; InputError("--vary", ...) for a missing '=' or an empty list.
Vary parse_vary(const std::string& arg);
/// "V1,V2,[1,0,0],{"a":[1,2]}" split at the commas outside brackets and quotes.
std::vector<std::string> split_top_level(const std::string& text);

/// A sweep's definition, as DIR/sweep.json keeps it (a second sweep into DIR must match it).
struct Definition {
    std::string scene;                ///< absolute path of the scene file
    std::vector<Vary> vary;           ///< in the order given: the first varies slowest
    std::vector<std::string> sets;    ///< KEY=VALUE for every run
    std::string flipsim;              ///< the flipsim program the jobs run (absolute)
};

enum class Status { Pending, Done, Failed, Interrupted };
const char* to_string(Status s);

/// One combination: its folder name under DIR (from the varied values, safe characters only:
/// letters, digits, '.', '_', '+', '-', '=' and ',' between keys), its values, its status.
struct Run {
    std::string name;
    std::vector<std::string> values;  ///< one per Vary, as given
    Status status = Status::Pending;
    int exit_code = 0;                ///< of the last attempt (Failed: why)
};

struct Sweep {
    std::string dir;  ///< absolute
    Definition def;
    std::vector<Run> runs;
    double peak_bytes = 0;  ///< the largest run's memory estimate
};

/// Every combination, validated (each scene read with its overrides; all failures listed in
/// one InputError before anything is written), then DIR/sweep.json, DIR/jobs.txt and
/// DIR/manifest.csv written. A folder that holds the same sweep keeps its manifest's statuses;
/// one holding another sweep is refused unless `force` (then the manifest starts afresh).
Sweep prepare(const Definition& def, const std::string& dir, bool force);
/// The sweep DIR holds (its sweep.json and manifest.csv); InputError when it holds none.
Sweep open(const std::string& dir);
/// The `flipsim run` command line of a run (shell-quoted), as jobs.txt holds it.
std::string job_line(const Sweep& s, const Run& r);

/// Runs the pending, interrupted and failed-but-not-bad-input runs with GNU parallel (at most
/// `jobs` at once, 0: as many as the cores and the runs' memory estimates allow), interrupted
/// ones with --resume. SIGINT/SIGTERM stop every run cleanly (each checkpoints); a second
/// call goes on. Prints a line per finished run and a count with an ETA unless `quiet`.
/// Returns 0 when every run is done, 3 when stopped by a signal, 1 when a run failed.
int run(Sweep& s, int jobs, bool quiet);

/// DIR/sweep.sbatch: a Slurm job array over jobs.txt (SIGTERM before the time limit, then
/// requeue; a requeued task resumes from its checkpoint). Returns its path.
std::string write_sbatch(const Sweep& s, const std::string& partition, const std::string& time, int cpus);

/// DIR/summary.csv: per run its folder, its varied values, its status, its final volume drift
/// (last liquid_volume / frame 0's − 1) and its last stats.csv row. Returns its path.
std::string collect(Sweep& s);

/// The statuses as the run folders show them (done: the last frame's row in stats.csv;
/// interrupted: a checkpoint short of it), for runs run by another engine (Slurm).
void refresh_from_folders(Sweep& s);
void write_manifest(const Sweep& s);

}  // namespace flipsim::sweep

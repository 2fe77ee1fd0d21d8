#include "runner/sweep.h"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "flipsim/core/error.h"
#include "flipsim/core/parallel.h"
#include "flipsim/run.h"
#include "flipsim/sim/memory_estimate.h"
#include "io/checkpoint.h"
#include "io/output.h"
#include "io/process.h"
#include "runner/run_folder.h"

extern char** environ;

namespace flipsim::sweep {

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

std::string read_file(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
}

/// 'text' for a POSIX shell (the jobs' lines go through one).
std::string quote(const std::string& s) {
    std::string q = "'";
    for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return q + "'";
}

/// A CSV field (RFC 4180): quoted when it holds a comma, a quote or a line break.
std::string csv_field(const std::string& s) {
    if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
    std::string q = "\"";
    for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
    return q + "\"";
}

/// t += "," + field, CSV-quoted (written as two appends: GCC 12 warns, wrongly, of the sum).
void add_field(std::string& t, const std::string& field) {
    t += ',';
    t += csv_field(field);
}

std::vector<std::string> csv_split(const std::string& line) {
    std::vector<std::string> f(1);
    bool in = false;
    for (size_t i = 0; i < line.size(); ++i) {
        const char c = line[i];
        if (in) {
            if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') f.back() += '"', ++i;
            else if (c == '"') in = false;
            else f.back() += c;
        } else if (c == '"') {
            in = true;
        } else if (c == ',') {
            f.emplace_back();
        } else if (c != '\r') {
            f.back() += c;
        }
    }
    return f;
}

/// A value as a folder name part: letters, digits, '.', '+' and '-' kept, runs of anything
/// else one '_' (so [1,0,0] is 1_0_0 and "flip" is flip).
std::string safe(const std::string& v) {
    std::string s;
    for (char c : v) {
        const bool keep = std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '+' || c == '-';
        if (keep) s += c;
        else if (!s.empty() && s.back() != '_') s += '_';
    }
    while (!s.empty() && s.back() == '_') s.pop_back();
    return s.empty() ? "_" : s;
}

json definition_json(const Definition& d) {
    json v = json::array();
    for (const Vary& x : d.vary) v.push_back({{"key", x.key}, {"values", x.values}});
    return {{"scene", d.scene}, {"vary", v}, {"set", d.sets}};
}

/// Each run's name: key=value parts joined by ',', a key by its last dotted part unless two
/// varied keys share it; a name two combinations would share gets its index appended.
void name_runs(const Definition& d, std::vector<Run>& runs) {
    std::vector<std::string> label;
    for (const Vary& v : d.vary) label.push_back(v.key.substr(v.key.rfind('.') + 1));
    for (size_t a = 0; a < label.size(); ++a)
        for (size_t b = 0; b < label.size(); ++b)
            if (a != b && label[a] == d.vary[b].key.substr(d.vary[b].key.rfind('.') + 1)) label[a] = d.vary[a].key;
    std::set<std::string> seen;
    for (size_t r = 0; r < runs.size(); ++r) {
        std::string n;
        for (size_t k = 0; k < label.size(); ++k) {
            if (k) n += ',';
            n += safe(label[k]);
            n += '=';
            n += safe(runs[r].values[k]);
        }
        if (seen.count(n)) {
            n += '_';
            n += std::to_string(r);
        }
        seen.insert(n);
        runs[r].name = n;
    }
}

std::vector<std::string> overrides(const Definition& d, const Run& r) {
    std::vector<std::string> o = d.sets;
    for (size_t k = 0; k < d.vary.size(); ++k) o.push_back(d.vary[k].key + "=" + r.values[k]);
    return o;
}

bool has_checkpoint(const fs::path& run_dir) { return !io::checkpoint_frames(run_dir.string()).empty(); }

void read_manifest(Sweep& s) {
    const fs::path p = fs::path(s.dir) / "manifest.csv";
    std::ifstream in(p);
    std::string line;
    if (!std::getline(in, line)) return;
    std::map<std::string, Run*> by_name;
    for (Run& r : s.runs) by_name[r.name] = &r;
    while (std::getline(in, line)) {
        const std::vector<std::string> f = csv_split(line);
        if (f.size() < 3 || !by_name.count(f[0])) continue;
        Run& r = *by_name[f[0]];
        const std::string& st = f[f.size() - 2];
        r.status = st == "done" ? Status::Done : st == "failed" ? Status::Failed : st == "interrupted" ? Status::Interrupted : Status::Pending;
        r.exit_code = std::atoi(f.back().c_str());
    }
}

std::vector<Run> combinations(const Definition& d) {
    std::vector<Run> runs(1);
    for (const Vary& v : d.vary) {
        std::vector<Run> next;
        for (const Run& r : runs)
            for (const std::string& value : v.values) {
                Run n = r;
                n.values.push_back(value);
                next.push_back(n);
            }
        runs = std::move(next);
    }
    return runs;
}

std::atomic<int> g_signals{0};
extern "C" void on_sweep_stop_signal(int) { g_signals.fetch_add(1); }

/// The processes whose parent is `pid` (from /proc).
std::vector<pid_t> children_of(pid_t pid) {
    std::vector<pid_t> kids;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator("/proc", ec)) {
        const std::string name = e.path().filename().string();
        if (name.empty() || !std::all_of(name.begin(), name.end(), ::isdigit)) continue;
        const std::string stat = read_file(e.path() / "stat");
        const size_t close = stat.rfind(')');
        if (close == std::string::npos) continue;
        std::istringstream rest(stat.substr(close + 2));
        char state;
        long ppid = 0;
        rest >> state >> ppid;
        if (ppid == pid) kids.push_back(pid_t(std::stol(name)));
    }
    return kids;
}

struct JoblogEntry {
    size_t seq = 0;
    double runtime = 0;
    int exitval = 0, signal = 0;
};

/// The joblog's entries after the header, from line `from` on.
std::vector<JoblogEntry> read_joblog(const fs::path& p, size_t& lines_read) {
    std::vector<JoblogEntry> out;
    std::ifstream in(p);
    std::string line;
    size_t n = 0;
    while (std::getline(in, line)) {
        if (n++ < lines_read + 1) continue;  // the header, and lines already seen
        std::vector<std::string> f;
        std::stringstream ss(line);
        std::string x;
        while (std::getline(ss, x, '\t')) f.push_back(x);
        if (f.size() < 9) break;  // a line still being written
        JoblogEntry e;
        e.seq = size_t(std::stoul(f[0]));
        e.runtime = std::atof(f[3].c_str());
        e.exitval = std::atoi(f[6].c_str());
        e.signal = std::atoi(f[7].c_str());
        out.push_back(e);
        ++lines_read;
    }
    return out;
}

std::string seconds_text(double s) {
    char b[32];
    if (s < 60) std::snprintf(b, sizeof b, "%.1f s", s);
    else if (s < 3600) std::snprintf(b, sizeof b, "%d min %02d s", int(s) / 60, int(s) % 60);
    else std::snprintf(b, sizeof b, "%d h %02d min", int(s) / 3600, (int(s) % 3600) / 60);
    return b;
}

}  // namespace

const char* to_string(Status s) {
    switch (s) {
        case Status::Done: return "done";
        case Status::Failed: return "failed";
        case Status::Interrupted: return "interrupted";
        default: return "pending";
    }
}

std::vector<std::string> split_top_level(const std::string& text) {
    std::vector<std::string> out(1);
    int depth = 0;
    bool in_string = false;
    for (size_t i = 0; i < text.size(); ++i) {
        const char c = text[i];
        if (in_string) {
            if (c == '\\' && i + 1 < text.size()) out.back() += c, out.back() += text[++i];
            else {
                if (c == '"') in_string = false;
                out.back() += c;
            }
            continue;
        }
        if (c == '"') in_string = true;
        else if (c == '[' || c == '{') ++depth;
        else if ((c == ']' || c == '}') && depth > 0) --depth;
        if (c == ',' && depth == 0) out.emplace_back();
        else out.back() += c;
    }
    return out;
}

Vary parse_vary(const std::string& arg) {
    const size_t eq = arg.find('=');
    if (eq == std::string::npos || eq == 0)
        throw InputError("--vary", arg, "expected KEY=V1,V2,... (a dotted scene key, '=', then comma-separated values)");
    Vary v;
    v.key = arg.substr(0, eq);
    const std::string list = arg.substr(eq + 1);
    if (list.empty()) throw InputError("--vary", arg, "expected at least one value after '=', got an empty list");
    v.values = split_top_level(list);
    for (const std::string& x : v.values)
        if (x.empty()) throw InputError("--vary", arg, "expected a value between every two commas, got an empty one");
    std::set<std::string> distinct(v.values.begin(), v.values.end());
    if (distinct.size() != v.values.size()) throw InputError("--vary", arg, "a value is given twice");
    return v;
}

void write_manifest(const Sweep& s) {
    std::string t = "run";
    for (const Vary& v : s.def.vary) add_field(t, v.key);
    t += ",status,exit_code\n";
    for (const Run& r : s.runs) {
        t += csv_field(r.name);
        for (const std::string& v : r.values) add_field(t, v);
        t += std::string(",") + to_string(r.status) + "," + (r.status == Status::Failed ? std::to_string(r.exit_code) : "") + "\n";
    }
    io::write_file_atomic((fs::path(s.dir) / "manifest.csv").string(), t);
}

std::string job_line(const Sweep& s, const Run& r) {
    std::string l = quote(s.def.flipsim) + " run " + quote(s.def.scene);
    for (const std::string& o : overrides(s.def, r)) l += " --set " + quote(o);
    return l + " --out " + quote((fs::path(s.dir) / r.name).string()) + " -q";
}

Sweep prepare(const Definition& def, const std::string& dir, bool force) {
    if (def.vary.empty()) throw InputError("--vary", "", "expected at least one --vary KEY=V1,V2,...");
    std::set<std::string> keys;
    for (const Vary& v : def.vary)
        if (!keys.insert(v.key).second) throw InputError("--vary", v.key, "the key is varied twice: give its values in one --vary");
    Sweep s;
    s.dir = fs::absolute(dir).lexically_normal().string();
    s.def = def;
    s.runs = combinations(def);
    name_runs(def, s.runs);
    // Every combination read before anything is written; all failures said at once.
    std::string bad;
    int failures = 0;
    for (const Run& r : s.runs) {
        try {
            const Scene scene = load_scene(def.scene, overrides(def, r));
            s.peak_bytes = std::max(s.peak_bytes, estimate_memory(scene).peak_bytes);
        } catch (const InputError& e) {
            if (failures++ < 20) bad += "\n  " + r.name + ": " + e.what();
        }
    }
    if (failures)
        throw InputError(def.scene, "", std::to_string(failures) + " of " + std::to_string(s.runs.size()) +
                                            " combinations do not validate, so nothing was written:" + bad);
    const fs::path sj = fs::path(s.dir) / "sweep.json";
    std::error_code ec;
    const bool same = fs::exists(sj, ec) && [&] {
        try {
            json old = json::parse(read_file(sj));
            old.erase("flipsim");
            return old == definition_json(def);
        } catch (const std::exception&) {
            return false;
        }
    }();
    if (fs::exists(sj, ec) && !same && !force)
        throw InputError(sj.string(), "", "the folder holds another sweep (another scene, --vary or --set); "
                                          "choose another --out, or --force to replace its manifest");
    io::prepare_output_dir(s.dir);
    if (same) read_manifest(s);
    json j = definition_json(def);
    j["flipsim"] = def.flipsim;
    io::write_file_atomic(sj.string(), j.dump(2) + "\n");
    std::string jobs;
    for (const Run& r : s.runs) jobs += job_line(s, r) + "\n";
    io::write_file_atomic((fs::path(s.dir) / "jobs.txt").string(), jobs);
    write_manifest(s);
    return s;
}

Sweep open(const std::string& dir) {
    const fs::path sj = fs::path(dir) / "sweep.json";
    std::error_code ec;
    if (!fs::exists(sj, ec)) throw InputError(sj.string(), "", "missing: not a sweep folder (flipsim sweep SCENE --vary ... --out DIR makes one)");
    Definition d;
    try {
        const json j = json::parse(read_file(sj));
        d.scene = j.at("scene").get<std::string>();
        d.sets = j.at("set").get<std::vector<std::string>>();
        d.flipsim = j.value("flipsim", std::string());
        for (const json& v : j.at("vary")) d.vary.push_back({v.at("key").get<std::string>(), v.at("values").get<std::vector<std::string>>()});
    } catch (const std::exception& e) {
        throw InputError(sj.string(), "", std::string("not a sweep definition: ") + e.what());
    }
    Sweep s;
    s.dir = fs::absolute(dir).lexically_normal().string();
    s.def = d;
    s.runs = combinations(d);
    name_runs(d, s.runs);
    read_manifest(s);
    return s;
}

int run(Sweep& s, int jobs, bool quiet) {
    const std::string parallel = io::find_program("parallel");
    if (parallel.empty())
        throw ProgramMissing("flipsim sweep --run needs GNU parallel (Debian: apt install parallel); or run " +
                             (fs::path(s.dir) / "jobs.txt").string() + " with another job engine");
    std::vector<size_t> todo;
    for (size_t r = 0; r < s.runs.size(); ++r)
        if (s.runs[r].status != Status::Done && !(s.runs[r].status == Status::Failed && s.runs[r].exit_code == 2)) todo.push_back(r);
    const int cores = default_thread_count();
    const double avail = runner::available_memory();
    // Runs started together each see the same free memory in their own check: the count that
    // fits is decided here, from the largest run's estimate.
    const int fit = int(std::clamp(std::floor(0.9 * avail / std::max(s.peak_bytes, 1.0)), 1.0, 1e6));
    int n = jobs > 0 ? jobs : cores;
    if (n > fit && !quiet)
        std::fprintf(stderr, "flipsim sweep: %d runs at once, not %d: each needs up to %.0f MiB, %.0f MiB are available\n", fit, n,
                     s.peak_bytes / 1048576.0, avail / 1048576.0);
    n = std::max(1, std::min({n, fit, int(std::max<size_t>(todo.size(), 1))}));
    const int threads = std::max(1, cores / n);
    if (todo.empty()) {
        if (!quiet) std::fprintf(stderr, "flipsim sweep: all %zu runs are done (%s)\n", s.runs.size(), s.dir.c_str());
        return 0;
    }
    std::string lines;
    for (size_t r : todo) {
        const Run& run = s.runs[r];
        const fs::path rd = fs::path(s.dir) / run.name;
        if (run.status == Status::Interrupted && has_checkpoint(rd))
            lines += quote(s.def.flipsim) + " run --resume " + quote(rd.string()) + " -q";
        else
            lines += job_line(s, run);
        lines += " --threads " + std::to_string(threads) + "\n";
    }
    const fs::path now = fs::path(s.dir) / "jobs_now.txt", joblog = fs::path(s.dir) / "joblog.txt";
    io::write_file_atomic(now.string(), lines);
    std::error_code ec;
    fs::remove(joblog, ec);
    if (!quiet)
        std::fprintf(stderr, "flipsim sweep: %zu of %zu runs to go, %d at once on %d threads each (GNU parallel) -> %s\n", todo.size(),
                     s.runs.size(), n, threads, s.dir.c_str());

    // GNU parallel in a process group of its own, so a Ctrl-C reaches this process alone: it
    // tells parallel to start nothing new (SIGHUP) and each running flipsim to checkpoint and
    // stop (SIGTERM to its job's group), and waits for them. --termseq: were parallel itself
    // killed, one TERM and a long wait, not its quick second TERM, which ends a run at once.
    const std::vector<std::string> args = {parallel, "--will-cite", "--jobs", std::to_string(n), "--joblog", joblog.string(),
                                           "--termseq", "TERM,86400000,KILL,25", "-a", now.string()};
    std::vector<char*> argv;
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    posix_spawnattr_t attr;
    posix_spawnattr_init(&attr);
    posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETPGROUP);
    posix_spawnattr_setpgroup(&attr, 0);
    g_signals = 0;
    struct sigaction sa{}, old_int{}, old_term{};
    sa.sa_handler = on_sweep_stop_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, &old_int);
    sigaction(SIGTERM, &sa, &old_term);
    pid_t pid = 0;
    const int spawned = posix_spawn(&pid, parallel.c_str(), nullptr, &attr, argv.data(), environ);
    posix_spawnattr_destroy(&attr);
    if (spawned != 0) {
        sigaction(SIGINT, &old_int, nullptr);
        sigaction(SIGTERM, &old_term, nullptr);
        throw ProgramMissing("cannot start " + parallel + ": " + std::strerror(spawned));
    }
    const auto t0 = std::chrono::steady_clock::now();
    size_t seen = 0, finished = 0;
    double runtime_sum = 0;
    int forwarded = 0;
    std::set<pid_t> told;
    std::map<size_t, JoblogEntry> results;
    int status = 0;
    for (;;) {
        const pid_t w = waitpid(pid, &status, WNOHANG);
        for (const JoblogEntry& e : read_joblog(joblog, seen)) {
            results[e.seq] = e;
            ++finished;
            runtime_sum += e.runtime;
            if (quiet || e.seq == 0 || e.seq > todo.size()) continue;
            const Run& r = s.runs[todo[e.seq - 1]];
            const char* what = e.signal ? "killed" : e.exitval == 0 ? "done" : e.exitval == 3 ? "interrupted" : "failed";
            const size_t left = todo.size() - finished;
            const double eta = left ? runtime_sum / double(finished) * std::ceil(double(left) / n) : 0;
            const std::string how = e.signal ? "signal " + std::to_string(e.signal) : "exit " + std::to_string(e.exitval);
            std::fprintf(stderr, "flipsim sweep: [%zu/%zu] %s: %s (%s) in %s%s\n", finished, todo.size(), r.name.c_str(), what,
                         how.c_str(), seconds_text(e.runtime).c_str(), left ? (", ETA " + seconds_text(eta)).c_str() : "");
        }
        if (w == pid) break;
        const int sig = g_signals.load();
        if (sig > forwarded) {
            if (forwarded == 0) {
                kill(pid, SIGHUP);  // start nothing new, wait for the running ones
                if (!quiet) std::fprintf(stderr, "flipsim sweep: stopping: each running run checkpoints and stops (again to end them at once)\n");
            }
            told.clear();  // a second signal goes to every run again: flipsim then ends at once
            forwarded = sig;
        }
        if (forwarded > 0)
            for (pid_t c : children_of(pid))  // each job leads its own process group
                if (told.insert(c).second && kill(-c, SIGTERM) != 0) kill(c, SIGTERM);
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    sigaction(SIGINT, &old_int, nullptr);
    sigaction(SIGTERM, &old_term, nullptr);
    for (size_t k = 0; k < todo.size(); ++k) {
        Run& r = s.runs[todo[k]];
        const auto it = results.find(k + 1);
        if (it == results.end()) continue;  // not started: as it was
        const JoblogEntry& e = it->second;
        if (e.exitval == 0 && e.signal == 0) r.status = Status::Done, r.exit_code = 0;
        else if (e.exitval == 3 || e.signal != 0)
            r.status = has_checkpoint(fs::path(s.dir) / r.name) ? Status::Interrupted : Status::Pending, r.exit_code = 3;
        else r.status = Status::Failed, r.exit_code = e.exitval;
    }
    write_manifest(s);
    fs::remove(now, ec);
    size_t counts[4] = {0, 0, 0, 0};
    for (const Run& r : s.runs) ++counts[int(r.status)];
    if (!quiet)
        std::fprintf(stderr, "flipsim sweep: %zu done, %zu failed, %zu interrupted, %zu pending after %s -> %s\n",
                     counts[int(Status::Done)], counts[int(Status::Failed)], counts[int(Status::Interrupted)], counts[int(Status::Pending)],
                     seconds_text(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()).c_str(),
                     (fs::path(s.dir) / "manifest.csv").c_str());
    if (forwarded > 0) return 3;
    if (counts[int(Status::Failed)] > 0) return 1;
    return counts[int(Status::Done)] == s.runs.size() ? 0 : 3;
}

std::string write_sbatch(const Sweep& s, const std::string& partition, const std::string& time, int cpus) {
    const size_t n = s.runs.size();
    std::string t = "#!/bin/bash\n";
    t += "# A Slurm job array over jobs.txt (written by flipsim sweep --slurm): task i runs line i + 1.\n";
    t += "# Slurm sends SIGTERM " + std::string("120 s before the time limit; the run checkpoints and the task is requeued,\n");
    t += "# and a requeued task resumes from its checkpoint (flipsim run --resume).\n";
    t += "#SBATCH --job-name=flipsim-sweep\n";
    t += "#SBATCH --array=0-" + std::to_string(n - 1) + "\n";
    t += "#SBATCH --cpus-per-task=" + std::to_string(cpus) + "\n";
    if (!time.empty()) t += "#SBATCH --time=" + time + "\n";
    if (!partition.empty()) t += "#SBATCH --partition=" + partition + "\n";
    t += "#SBATCH --signal=B:TERM@120\n";
    t += "#SBATCH --requeue\n";
    t += "#SBATCH --open-mode=append\n";
    t += "#SBATCH --output=" + (fs::path(s.dir) / "slurm-%A_%a.out").string() + "\n";
    t += "set -u\n";
    t += "cd " + quote(s.dir) + "\n";
    t += "runs=(\n";
    for (const Run& r : s.runs) t += "  " + quote(r.name) + "\n";
    t += ")\n";
    t += "i=${SLURM_ARRAY_TASK_ID:?run me with sbatch}\n";
    t += "dir=${runs[$i]}\n";
    t += "threads=${SLURM_CPUS_PER_TASK:-" + std::to_string(cpus) + "}\n";
    t += "if compgen -G \"$dir/checkpoint/frame_*.ckpt\" > /dev/null; then\n";
    t += "  " + quote(s.def.flipsim) + " run --resume \"$dir\" -q --threads \"$threads\" &\n";
    t += "else\n";
    t += "  eval \"$(sed -n \"$((i + 1))p\" jobs.txt) --threads $threads\" &\n";
    t += "fi\n";
    t += "pid=$!\n";
    t += "# Before the time limit: the run checkpoints (exit 3) and the task goes back in the queue.\n";
    t += "trap 'kill -TERM $pid; wait $pid; code=$?; if [ $code -eq 3 ]; then scontrol requeue \"${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}\"; fi; exit $code' TERM\n";
    t += "wait $pid\n";
    t += "exit $?\n";
    const std::string path = (fs::path(s.dir) / "sweep.sbatch").string();
    io::write_file_atomic(path, t);
    fs::permissions(path, fs::perms::owner_exec | fs::perms::group_exec, fs::perm_options::add);
    return path;
}

void refresh_from_folders(Sweep& s) {
    for (Run& r : s.runs) {
        const fs::path rd = fs::path(s.dir) / r.name;
        std::error_code ec;
        if (!fs::exists(rd / "stats.csv", ec)) continue;
        int frames = -1;
        try {
            frames = json::parse(read_file(rd / "scene.json"), nullptr, true, true).at("output").at("frames").get<int>();
        } catch (const std::exception&) {
            continue;
        }
        std::istringstream in(read_file(rd / "stats.csv"));
        std::string line, last;
        while (std::getline(in, line))
            if (!line.empty()) last = line;
        const int frame = std::atoi(last.c_str());
        if (frame == frames && last.rfind("frame", 0) != 0) r.status = Status::Done, r.exit_code = 0;
        else if (r.status != Status::Failed && has_checkpoint(rd)) r.status = Status::Interrupted;
    }
}

std::string collect(Sweep& s) {
    refresh_from_folders(s);
    write_manifest(s);
    std::string header, body;
    for (const Run& r : s.runs) {
        // The run's stats.csv once: its header, frame 0's row and the last.
        std::vector<std::string> lines;
        std::istringstream in(read_file(fs::path(s.dir) / r.name / "stats.csv"));
        for (std::string l; std::getline(in, l);)
            if (!l.empty()) lines.push_back(l);
        std::string row = csv_field(r.name);
        for (const std::string& v : r.values) add_field(row, v);
        row += std::string(",") + to_string(r.status) + ",";
        if (lines.size() >= 2) {
            if (header.empty()) header = lines[0];
            const std::vector<std::string> h = csv_split(lines[0]), f0 = csv_split(lines[1]), fl = csv_split(lines.back());
            const size_t vol = size_t(std::find(h.begin(), h.end(), "liquid_volume") - h.begin());
            const size_t wall_at = size_t(std::find(h.begin(), h.end(), "wall_seconds") - h.begin());
            double wall = 0;
            for (size_t k = 1; k < lines.size() && wall_at < h.size(); ++k) wall += std::atof(csv_split(lines[k])[wall_at].c_str());
            char b[64] = "";
            if (vol < f0.size() && vol < fl.size() && std::atof(f0[vol].c_str()) > 0)
                std::snprintf(b, sizeof b, "%.9g", std::atof(fl[vol].c_str()) / std::atof(f0[vol].c_str()) - 1.0);
            row += std::string(b) + ",";
            std::snprintf(b, sizeof b, "%.6g", wall);
            row += std::string(b) + "," + lines.back();
        } else {
            row += ",";
        }
        body += row + "\n";
    }
    std::string t = "run";
    for (const Vary& v : s.def.vary) add_field(t, v.key);
    t += ",status,volume_drift,total_wall_seconds";
    if (!header.empty()) {
        t += ',';
        t += header;  // already CSV
    }
    t += "\n" + body;
    const std::string path = (fs::path(s.dir) / "summary.csv").string();
    io::write_file_atomic(path, t);
    return path;
}

}  // namespace flipsim::sweep

/// `flipsim plot OUT_DIR`: PNG plots of a run's stats.csv in OUT_DIR/plots/, drawn by
/// matplotlib through a Python script built into the binary (cli/plot_stats.py). The CSV is
/// checked here first, so a malformed one gets one message naming the file and the line.

#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "cli/commands.h"
#include "cli/guarded.h"
#include "cli/plot_script.h"
#include "cli/python_script.h"
#include "flipsim/core/error.h"
#include "io/output.h"

namespace flipsim::cli {

namespace fs = std::filesystem;

namespace {

std::vector<std::string> split(const std::string& line) {
    std::vector<std::string> f;
    std::stringstream s(line);
    std::string x;
    while (std::getline(s, x, ',')) f.push_back(x);
    if (!line.empty() && line.back() == ',') f.emplace_back();
    return f;
}

/// Throws InputError naming the file and line unless it is a stats.csv: a header with the
/// columns the plots need, then rows of as many numbers.
void check_stats_csv(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(path, "", "missing or unreadable; expected the stats.csv that flipsim run writes");
    std::string line;
    if (!std::getline(in, line)) throw InputError(path, "1", "empty file; expected a header line of column names");
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::vector<std::string> header = split(line);
    for (const char* need : {"frame", "time", "liquid_volume", "kinetic_energy", "max_speed", "max_divergence", "pressure_iterations"}) {
        bool found = false;
        for (const std::string& h : header) found = found || h == need;
        if (!found) throw InputError(path, "1", std::string("missing column '") + need + "' in the header (expected the header flipsim run writes)");
    }
    int lineno = 1, rows = 0;
    while (std::getline(in, line)) {
        ++lineno;
        if (!line.empty() && line.back() == '\r') line.pop_back();
        if (line.empty()) continue;
        const std::vector<std::string> f = split(line);
        if (f.size() != header.size())
            throw InputError(path, std::to_string(lineno), "expected " + std::to_string(header.size()) +
                                                               " comma-separated values (one per header column), got " + std::to_string(f.size()));
        for (size_t c = 0; c < f.size(); ++c) {
            // Decimal or exponent notation, inf or nan: what Python's float() reads too.
            double v = 0;
            const char* b = f[c].data();
            const char* e = b + f[c].size();
            if (b != e && *b == '+') ++b;
            const auto r = std::from_chars(b, e, v);
            if (f[c].empty() || r.ec != std::errc() || r.ptr != e || f[c].find('(') != std::string::npos)
                throw InputError(path, std::to_string(lineno), "column '" + header[c] + "': expected a number, got '" + f[c] + "'");
        }
        ++rows;
    }
    if (rows == 0) throw InputError(path, std::to_string(lineno), "no rows after the header: the run wrote no frame yet");
}

}  // namespace

int plot_command(const PlotOptions& o) {
    return guarded([&] {
        std::error_code ec;
        if (!fs::is_directory(o.out_dir, ec)) throw InputError(o.out_dir, "", "no such folder; expected the output folder of a flipsim run");
        const std::string stats = (fs::path(o.out_dir) / "stats.csv").string();
        check_stats_csv(stats);
        const std::string plots = (fs::path(o.out_dir) / "plots").string();
        io::prepare_output_dir(plots);
        const std::string out = run_python_script(kPlotScript, {stats, plots, std::to_string(o.width), std::to_string(o.height)},
                                                  "flipsim plot", "the plot script");
        if (!o.quiet) std::fprintf(stderr, "flipsim: plots of %s:\n%s", stats.c_str(), out.c_str());
        return 0;
    });
}

}  // namespace flipsim::cli

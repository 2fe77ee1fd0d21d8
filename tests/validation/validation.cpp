// flipsim_validation: the validation suite (docs/validation.md). Each case runs a scene, measures
// a quantity with an analytic or experimental reference, prints measured against expected and
// holds it to a bound. For the report it writes, per case, OUT/CASE.json (the table) and
// OUT/CASE.csv (the time series the plot shows); scripts/validation_report.py turns them into
// docs/validation.md. Exit code 0 when every case run met its bounds, 1 otherwise, 2 on bad
// arguments.
//
//   flipsim_validation [--out DIR] CASE...     CASE: hydrostatic sloshing rotating_sphere
//                                              poisson column_collapse dam_break_volume, or all
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "flipsim/sim/diagnostics.h"
#include "flipsim/sim/simulation.h"
#include "io/scene_json.h"
#include "../pressure/sphere_poisson.h"
#include "../test_util.h"

using namespace flipsim;
using json = nlohmann::ordered_json;
namespace fs = std::filesystem;

namespace {

constexpr double kPi = 3.14159265358979323846;

std::string scene_path(const std::string& name) { return std::string(FLIPSIM_SOURCE_DIR) + "/scenes/" + name; }

/// One case's results: table rows (measured against expected, held or only reported) and the
/// columns of its time series.
struct Report {
    Report(std::string n, std::string t) : name(std::move(n)), title(std::move(t)) {}
    std::string name, title;
    json rows = json::array();
    std::vector<std::string> columns;
    std::vector<std::vector<double>> series;
    bool pass = true;
    json notes = json::array();

    /// A checked row: `ok` says whether `measured` meets `bound` (a phrase such as "≤ 1e-3").
    void check(const std::string& what, double measured, const std::string& expected, const std::string& bound, bool ok,
               const std::string& unit = "") {
        rows.push_back({{"what", what}, {"measured", measured}, {"expected", expected}, {"bound", bound},
                        {"unit", unit}, {"pass", ok}});
        pass = pass && ok;
        std::printf("  %-58s %12.6g %-6s expected %-22s bound %-14s %s\n", what.c_str(), measured, unit.c_str(),
                    expected.c_str(), bound.c_str(), ok ? "PASS" : "FAIL");
    }
    /// A row that is reported, not held to a bound.
    void report(const std::string& what, double measured, const std::string& expected, const std::string& unit = "") {
        rows.push_back({{"what", what}, {"measured", measured}, {"expected", expected}, {"bound", "reported"},
                        {"unit", unit}, {"pass", nullptr}});
        std::printf("  %-58s %12.6g %-6s expected %-22s (reported)\n", what.c_str(), measured, unit.c_str(), expected.c_str());
    }
    void row(std::vector<double> r) { series.push_back(std::move(r)); }

    void write(const fs::path& dir) const {
        json j = {{"case", name}, {"title", title}, {"pass", pass}, {"rows", rows}, {"notes", notes},
                  {"series", name + ".csv"}};
        std::ofstream(dir / (name + ".json")) << j.dump(2) << "\n";
        std::ofstream csv(dir / (name + ".csv"));
        for (size_t c = 0; c < columns.size(); ++c) csv << (c ? "," : "") << columns[c];
        csv << "\n";
        char buf[64];
        for (const auto& r : series) {
            for (size_t c = 0; c < r.size(); ++c) {
                std::snprintf(buf, sizeof buf, "%.9g", r[c]);
                csv << (c ? "," : "") << buf;
            }
            csv << "\n";
        }
    }
};

std::string num(double x, const char* fmt = "%.4g") {
    char b[64];
    std::snprintf(b, sizeof b, fmt, x);
    return b;
}

// ---------------------------------------------------------------------------------------------
// Hydrostatic tank: a 32³ tank filled to a height inside a cell (17.6 cells), 2 s.

Report hydrostatic() {
    Report r("hydrostatic", "Hydrostatic tank: rest and pressure against ρ g depth");
    Scene s = io::load_scene_file(scene_path("still_tank.json"));
    const double h = s.liquids[0].shape.max.y;
    Simulation sim(s);
    r.columns = {"t", "max_speed"};
    double fastest = 0;
    bool finite = true;
    while (sim.time() < 2.0 - 1e-9) {
        const FrameStats f = sim.advance_frame();
        r.row({f.time, f.max_speed});
        finite = finite && std::isfinite(f.max_speed);
        fastest = std::max(fastest, f.max_speed);
    }
    r.check("max particle speed over 2 s", fastest, "0", "≤ 1e-5", finite && fastest <= 1e-5, "m/s");
    // Pressure along the tank's central column (the solver keeps q/dt = p / (ρ dx) per cell).
    const SimulationState st = sim.state();
    const GridSpec& g = sim.grid();
    const double rho = s.solver.density, gacc = -s.gravity.y;
    double worst = st.pressure_last.size() == g.cell_count() ? 0.0 : INFINITY;  // the warm start keeps it
    r.notes.push_back("pressure column: i = k = " + std::to_string(g.n.x / 2));
    for (int j = 0; j < g.n.y && std::isfinite(worst); ++j) {
        const double y = g.cell_center(0, j, 0).y;
        if (y >= h) break;
        const double p = st.pressure_last[g.cell_index(g.n.x / 2, j, g.n.z / 2)] * rho * g.dx;
        const double want = rho * gacc * (h - y);
        const double e = std::abs(p - want) / (rho * gacc * h);
        worst = std::isfinite(e) ? std::max(worst, e) : INFINITY;  // a NaN pressure fails
    }
    r.check("pressure along a column: max |p - ρ g (h - y)| / (ρ g h)", worst, "0", "≤ 1e-4", worst <= 1e-4);
    return r;
}

// ---------------------------------------------------------------------------------------------
// Sloshing: the first mode of a rectangular tank (L = 1 m, depth h = 0.5 m, 64 cells along the
// tank, a 4-cell slab across it), started from a tilted surface (amplitude 1 cm at the walls,
// 81 % of it in the first mode). The liquid's centre of mass along x swings with that mode.

struct Sloshing {
    double period = 0, decay = 0;  // period (s) and amplitude ratio per period
    int crossings = 0;
};

/// Period from the zero crossings and decay from the half cycles' extremes of x(t) about its
/// least-squares line (the centre of mass drifts by about a millimetre over the run, which would
/// bias crossings about a constant mean).
Sloshing measure_sloshing(const std::vector<double>& t, const std::vector<double>& x) {
    const double n = double(x.size());
    double st = 0, sx = 0, stt = 0, stx = 0;
    for (size_t i = 0; i < x.size(); ++i) {
        st += t[i]; sx += x[i]; stt += t[i] * t[i]; stx += t[i] * x[i];
    }
    const double slope = (n * stx - st * sx) / (n * stt - st * st), icpt = (sx - slope * st) / n;
    std::vector<double> cross, peaks;
    double peak = 0;
    for (size_t i = 1; i < x.size(); ++i) {
        const double a = x[i - 1] - (icpt + slope * t[i - 1]), b = x[i] - (icpt + slope * t[i]);
        peak = std::max(peak, std::abs(b));
        if ((a < 0) != (b < 0)) {
            cross.push_back(t[i - 1] + (t[i] - t[i - 1]) * a / (a - b));
            if (cross.size() > 1) peaks.push_back(peak);  // the half cycle's extreme
            peak = 0;
        }
    }
    Sloshing s;
    s.crossings = int(cross.size());
    if (cross.size() >= 3) s.period = 2 * (cross.back() - cross.front()) / double(cross.size() - 1);
    if (peaks.size() >= 3) s.decay = std::pow(peaks.back() / peaks.front(), 2.0 / double(peaks.size() - 1));
    return s;
}

Report sloshing() {
    Report r("sloshing", "First sloshing mode of a rectangular tank: period and damping");
    const double L = 1.0, h = 0.5, a = 0.01, gacc = 9.81, k = kPi / L;
    const double omega = std::sqrt(gacc * k * std::tanh(k * h)), T = 2 * kPi / omega;
    const double duration = 3.2 * T;
    struct Run { std::string label, transfer; double flip; bool held; };
    const std::vector<Run> runs = {{"PIC", "pic", 0.0, false},       {"FLIP 0.3", "flip", 0.3, false},
                                   {"FLIP 0.6", "flip", 0.6, false}, {"FLIP 0.95", "flip", 0.95, true},
                                   {"FLIP 1", "flip", 1.0, false},   {"APIC", "apic", 0.0, true}};
    r.columns = {"t"};
    for (const Run& run : runs) r.columns.push_back("x_cm_" + run.transfer + "_" + num(run.flip, "%g"));
    std::vector<std::vector<double>> xs(runs.size());
    std::vector<double> ts;
    for (size_t q = 0; q < runs.size(); ++q) {
        const Run& run = runs[q];
        const std::string text = R"({"name": "sloshing", "domain": {"min": [0, 0, 0], "max": [1, 0.75, 0.0625], "resolution": [64, 48, 4]},
          "solver": {"transfer": ")" + run.transfer + R"(", "flip_ratio": )" + num(run.flip, "%g") + R"(},
          "liquids": [{"shape": "plane", "point": [0.5, 0.5, 0], "normal": [)" + num(-2 * a / L, "%.17g") + R"(, 1, 0]}],
          "output": {"fps": 60}})";
        const Scene s = io::parse_scene(text, "sloshing.json");
        Simulation sim(s);
        ts.clear();
        auto sample = [&] {
            const Particles& p = sim.particles();
            double sx = 0;
            for (size_t i = 0; i < p.size(); ++i) sx += p.x[i];
            ts.push_back(sim.time());
            xs[q].push_back(sx / double(p.size()));
        };
        sample();
        while (sim.time() < duration) {
            sim.advance_frame();
            sample();
        }
        const Sloshing m = measure_sloshing(ts, xs[q]);
        const double err = std::abs(m.period / T - 1);
        const std::string what = run.label + ": period";
        if (run.held) r.check(what, m.period, num(T) + " s", "within 1 %", err <= 0.01 && m.crossings >= 5, "s");
        else r.report(what, m.period, num(T) + " s", "s");
        r.report(run.label + ": amplitude ratio per period", m.decay, "1 (inviscid)");
    }
    for (size_t i = 0; i < ts.size(); ++i) {
        std::vector<double> row = {ts[i]};
        for (const auto& x : xs) row.push_back(i < x.size() ? x[i] : NAN);
        r.row(row);
    }
    r.notes.push_back("analytic: ω² = g k tanh(k h), k = π / L, L = 1 m, h = 0.5 m: T = " + num(T, "%.5g") + " s");
    return r;
}

// ---------------------------------------------------------------------------------------------
// Rotating sphere without gravity: angular momentum L(t)/L(0) over 0.5 s.

Report rotating_sphere() {
    Report r("rotating_sphere", "A rotating ball of liquid without gravity: angular momentum");
    // The last: APIC with a viscosity of 10 Pa·s, which a rigid rotation (no strain) must not feel
    // (Batty & Bridson's rotating-liquid test).
    const std::vector<std::pair<std::string, TransferKind>> kinds = {
        {"APIC", TransferKind::Apic}, {"FLIP 0.95", TransferKind::Flip}, {"PIC", TransferKind::Pic}, {"APIC, μ = 10 Pa·s", TransferKind::Apic}};
    r.columns = {"t", "L_apic", "L_flip", "L_pic", "L_apic_viscous"};
    std::vector<std::vector<double>> Ls(kinds.size());
    std::vector<double> ts;
    for (size_t q = 0; q < kinds.size(); ++q) {
        Scene s = io::load_scene_file(scene_path("rotating_sphere.json"));
        s.solver.transfer = kinds[q].second;
        if (q == 3) s.liquids[0].viscosity = 10.0;
        Simulation sim(s);
        const Vec3d c = s.liquids[0].rotation_center();
        // With APIC, the part of L the affine velocities carry too (sim/diagnostics.h).
        auto L = [&] { return angular_momentum(sim.particles(), sim.grid(), c, 1.0).z; };
        const double L0 = L();
        ts = {0.0};
        Ls[q] = {1.0};
        while (sim.time() < 0.5 - 1e-9) {
            sim.advance_frame();
            ts.push_back(sim.time());
            Ls[q].push_back(L() / L0);
        }
        const double lo = *std::min_element(Ls[q].begin(), Ls[q].end());
        const double hi = *std::max_element(Ls[q].begin(), Ls[q].end());
        if (q == 3) {
            // A rigid rotation has no strain, so viscosity must not spin it down (PIC loses 15 %
            // here); it still costs about 1 % over the inviscid run (docs/method.md).
            r.check("APIC, μ = 10 Pa·s: min L(t)/L(0) over 0.5 s", lo, "1 (rigid rotation has no strain)", "≥ 0.98", lo >= 0.98);
        } else if (kinds[q].second == TransferKind::Apic) {
            // The issue asks ≥ 0.98; held here to 1 % either way.
            r.check("APIC: min L(t)/L(0) over 0.5 s", lo, "1", "≥ 0.99", lo >= 0.99);
            r.check("APIC: max L(t)/L(0) over 0.5 s", hi, "1", "≤ 1.01", hi <= 1.01);
        } else {
            r.report(kinds[q].first + ": min L(t)/L(0) over 0.5 s", lo, "1");
        }
    }
    for (size_t i = 0; i < ts.size(); ++i) r.row({ts[i], Ls[0][i], Ls[1][i], Ls[2][i], Ls[3][i]});
    // APIC at other sizes: balls of 5, 8 and 12 cells in radius (0.25 m, the grid around them),
    // and the 5.6-cell ball at 28³ with the volume correction on, whose position correction
    // moves particles at the surface without changing their velocity (reported).
    struct Size { int cells; bool correction; };
    for (const Size& z : {Size{5, false}, Size{8, false}, Size{12, false}, Size{0, true}}) {
        std::vector<io::Override> ov;
        if (z.cells > 0) {
            const int n = 2 * z.cells + 10;
            ov = {{"domain.resolution", std::to_string(n)}, {"liquids.0.radius", num(double(z.cells) / n, "%.17g")}};
        } else {
            ov = {{"domain.resolution", "28"}, {"liquids.0.radius", "0.2"}, {"solver.volume_correction", "true"}};
        }
        Simulation sim(io::load_scene_file(scene_path("rotating_sphere.json"), ov));
        const Vec3d c = sim.scene().liquids[0].rotation_center();
        auto L = [&] { return angular_momentum(sim.particles(), sim.grid(), c, 1.0).z; };
        const double L0 = L();
        double lo = 1;
        while (sim.time() < 0.5 - 1e-9) {
            sim.advance_frame();
            lo = std::min(lo, L() / L0);
        }
        if (z.cells > 0)
            r.check("APIC, a ball of " + std::to_string(z.cells) + " cells in radius: min L(t)/L(0) over 0.5 s", lo, "1", "≥ 0.99", lo >= 0.99);
        else
            r.report("APIC, 5.6 cells at 28³, volume correction on: min L(t)/L(0) over 0.5 s", lo, "1");
    }
    return r;
}

// ---------------------------------------------------------------------------------------------
// Ghost-fluid Poisson convergence on a ball (p = cos(k r), p = 0 on the sphere), max norm.

Report poisson() {
    Report r("poisson", "Ghost-fluid free surface: convergence order of the pressure (max norm)");
    r.columns = {"n", "error_ghost_fluid", "error_p0_in_air"};
    std::vector<double> eg, ep;
    const int ns[] = {16, 32, 64, 128};
    for (int n : ns) {
        eg.push_back(test::sphere_poisson_error(n, true));
        ep.push_back(test::sphere_poisson_error(n, false));
        r.row({double(n), eg.back(), ep.back()});
    }
    const double og = std::log2(eg[1] / eg[3]) / 2, op = std::log2(ep[1] / ep[3]) / 2;
    r.check("ghost fluid: order from 32³ to 128³", og, "2", "≥ 1.8", og >= 1.8);
    r.report("p = 0 in air cells: order from 32³ to 128³", op, "1");
    r.check("ghost fluid: max error at 128³", eg[3], "0", "≤ p=0's / 10", eg[3] <= ep[3] / 10);
    return r;
}

// ---------------------------------------------------------------------------------------------
// Dam break volume over 10 s (32³).

Report dam_break_volume() {
    Report r("dam_break_volume", "Dam break: liquid volume over 10 s");
    // As users run it (the frame-end volume correction on: it steers toward the start volume, so
    // this holds the whole mechanism), and without the correction (what the solver alone keeps,
    // reported).
    r.columns = {"t", "volume_ratio", "particles", "volume_ratio_uncorrected"};
    std::vector<std::vector<double>> runs;
    for (const bool corrected : {true, false}) {
        Scene s = io::load_scene_file(scene_path("dam_break.json"));
        s.resolution = {32, 32, 32};
        s.solver.volume_correction = corrected;
        Simulation sim(s);
        const FrameStats f0 = sim.measure();
        std::vector<double> v = {1.0}, n = {double(f0.particles)}, t = {0.0};
        double worst = 0;
        while (sim.time() < 10.0 - 1e-9) {
            const FrameStats f = sim.advance_frame();
            const double ratio = f.liquid_volume / f0.liquid_volume;
            worst = std::isfinite(ratio) ? std::max(worst, std::abs(ratio - 1)) : INFINITY;
            v.push_back(ratio);
            n.push_back(double(f.particles));
            t.push_back(f.time);
        }
        if (corrected) {
            r.check("worst |V(t)/V(0) - 1| over 10 s (volume correction on, the default)", worst, "0", "≤ 0.01",
                    worst <= 0.01);
            runs = {t, v, n};
        } else {
            r.report("worst |V(t)/V(0) - 1| over 10 s, volume correction off", worst, "0");
            runs.push_back(v);
        }
    }
    for (size_t i = 0; i < runs[0].size(); ++i)
        r.row({runs[0][i], runs[1][i], runs[2][i], i < runs[3].size() ? runs[3][i] : NAN});
    // The particle upkeep (the volume correction and the density control) runs at fixed
    // simulated times, not per output frame: the same bound at other frame rates.
    for (const double fps : {10.0, 24.0, 60.0}) {
        Scene s = io::load_scene_file(scene_path("dam_break.json"));
        s.resolution = {32, 32, 32};
        s.output.fps = fps;
        Simulation sim(s);
        const double v0 = sim.measure().liquid_volume;
        double worst = 0;
        while (sim.time() < 10.0 - 1e-9) {
            const double ratio = sim.advance_frame().liquid_volume / v0;
            worst = std::isfinite(ratio) ? std::max(worst, std::abs(ratio - 1)) : INFINITY;
        }
        char what[96];
        std::snprintf(what, sizeof what, "worst |V(t)/V(0) - 1| over 10 s, frames at %g fps", fps);
        r.check(what, worst, "0", "≤ 0.01", worst <= 0.01);
    }
    r.notes.push_back("The volume correction and the density control run at the simulated times k / solver.upkeep_rate "
                      "(30 per second), whatever the frame rate.");
    return r;
}


// ---------------------------------------------------------------------------------------------
// Collapse of a liquid column (Martin & Moyce 1952, Phil. Trans. R. Soc. A 244, 312-324):
// a column a wide and n²a high against the wall at x = 0, released at t = 0, in a slab four
// cells thick (their plane case). Front Z = z/a against T = n t sqrt(g/a) (their Tables 1 and
// 2, 2¼ in column), residual height H = h/(n²a) at the wall against τ = t sqrt(g/a) (Tables 1
// and 6). Their clock starts before the gate is fully open: the table's T = 1.19 at Z = 1.44
// (n² = 2) is a normalisation, and solvers that release the column at once reach Z = 1.44
// about 0.25 earlier (Landet et al. 2018: 0.21-0.27), so the front is also compared with the
// simulated T shifted by that fixed 0.25, for Table 1 (normalised alike, T = 0.80 at Z = 1.44)
// too. Never fitted per run. Table 6's heights are on the heater clock and get no shift.

struct MMPoint { double t, v; };
// (T, Z): n² = 1 means of Table 1; n² = 2 means of Table 2 (2¼ in column), as transcribed in
// public validation data (RISE LiquidValidation.cpp, jax-sph dambreak_data.py; ENTROPY
// martin_moyce_1952.toml, Ocellaris plot_dam_break.py): the transcriptions agree within 0.01.
const std::vector<MMPoint> kFront1 = {{0.43, 1.11}, {0.62, 1.22}, {0.80, 1.44}, {0.97, 1.67}, {1.14, 1.89},
                                      {1.29, 2.11}, {1.45, 2.33}, {1.62, 2.56}, {1.76, 2.78}, {1.93, 3.00},
                                      {2.07, 3.22}, {2.24, 3.44}, {2.40, 3.67}, {2.54, 3.89}, {2.71, 4.11}};
const std::vector<MMPoint> kFront2 = {{0.41, 1.11}, {0.84, 1.22}, {1.19, 1.44}, {1.43, 1.67}, {1.63, 1.89},
                                      {1.83, 2.11}, {1.98, 2.33}, {2.20, 2.56}, {2.32, 2.78}, {2.51, 3.00},
                                      {2.65, 3.22}, {2.83, 3.44}, {2.97, 3.67}, {3.11, 3.89}, {3.33, 4.11}};
// (τ, H): n² = 1 (Table 1; jax-sph, Leakey et al. 2022), n² = 2 (Table 6, 2¼ in; ENTROPY, Ocellaris).
const std::vector<MMPoint> kHeight1 = {{0.80, 0.89}, {1.29, 0.78}, {1.74, 0.67}, {2.15, 0.56}, {2.57, 0.44}};
const std::vector<MMPoint> kHeight2 = {{0.56, 0.94}, {0.77, 0.89}, {0.93, 0.83}, {1.08, 0.78}, {1.28, 0.72},
                                       {1.46, 0.67}, {1.66, 0.61}, {1.84, 0.56}, {2.00, 0.50}, {2.21, 0.44}};

double interpolate(const std::vector<double>& x, const std::vector<double>& y, double at) {
    for (size_t i = 1; i < x.size(); ++i)
        if (x[i] >= at) return y[i - 1] + (y[i] - y[i - 1]) * (at - x[i - 1]) / (x[i] - x[i - 1]);
    return y.back();
}

/// RMS of the simulated y(x + shift) against a table's values at its x (NaN fails every bound).
double rms_against(const std::vector<MMPoint>& table, const std::vector<double>& x, const std::vector<double>& y,
                   double shift = 0) {
    double e2 = 0;
    for (const MMPoint& m : table) {
        const double v = interpolate(x, y, m.t - shift);
        e2 += (v - m.v) * (v - m.v);
    }
    return std::sqrt(e2 / double(table.size()));
}

Report column_collapse() {
    Report r("column_collapse", "Collapse of a liquid column against Martin & Moyce (1952)");
    const double a = 0.05715, gacc = 9.81;  // their 2¼ in column
    const int cells = 20;                   // across the column's width
    const double dx = a / cells;
    r.columns = {"n2", "T", "Z", "tau", "H"};
    for (const int n2 : {1, 2}) {
        const double n = std::sqrt(double(n2)), Tend = n2 == 1 ? 2.8 : 3.4;
        const double t_end = Tend / (n * std::sqrt(gacc / a));
        char text[1024];
        std::snprintf(text, sizeof text, R"({"name": "column", "domain": {"min": [0, 0, 0], "max": [%.17g, %.17g, %.17g],
          "resolution": [%d, %d, 4]}, "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [%.17g, %.17g, 1]}],
          "output": {"fps": %.17g}})", 5.5 * a, 2.4 * a, 4 * dx, int(5.5 * cells), int(2.4 * cells), a, n2 * a,
                      40 / t_end);
        const Scene s = io::parse_scene(text, "column.json");
        Simulation sim(s);
        std::vector<double> T, Z, tau, H;
        while (sim.time() < t_end) {
            sim.advance_frame();
            const Particles& p = sim.particles();
            double front = 0, top = 0;
            for (size_t i = 0; i < p.size(); ++i) {
                front = std::max(front, double(p.x[i]));
                if (p.x[i] < dx) top = std::max(top, double(p.y[i]));
            }
            T.push_back(n * sim.time() * std::sqrt(gacc / a));
            Z.push_back(front / a);
            tau.push_back(sim.time() * std::sqrt(gacc / a));
            H.push_back(top / (n2 * a));
            r.row({double(n2), T.back(), Z.back(), tau.back(), H.back()});
        }
        const double shift = 0.25;
        const auto& front = n2 == 1 ? kFront1 : kFront2;
        const double front_shifted = rms_against(front, T, Z, shift);
        const double herr = rms_against(n2 == 1 ? kHeight1 : kHeight2, tau, H);
        const std::string tag = "n² = " + std::to_string(n2) + ": ";
        r.report(tag + "front, RMS error in Z, no time shift", rms_against(front, T, Z), "0");
        r.check(tag + "front, RMS error in Z, T shifted by " + num(shift, "%.3g"), front_shifted, "0", "≤ 0.15",
                front_shifted <= 0.15);
        r.check(tag + "height at the wall, RMS error in H", herr, "0", "≤ 0.05", herr <= 0.05);
    }
    r.notes.push_back("front: max x of the particles; height: max y of the particles within one cell of the wall");
    return r;
}

// ---------------------------------------------------------------------------------------------
// A source's flux: a cylinder of radius r pointing down, its liquid leaving at speed v, into an
// empty tank 0.5 m square: the liquid outside the nozzle at time t is π r² v t.

Report source_flux() {
    Report r("source_flux", "Source: the flux of a nozzle into an empty tank");
    const double radius = 0.08, v = 2.0, h = 0.1;
    r.columns = {"t", "volume_out", "expected"};
    const Scene s = io::parse_scene(R"({"name": "flux", "domain": {"min": [0, 0, 0], "max": [0.5, 1, 0.5], "resolution": [24, 48, 24]},
      "sources": [{"shape": "cylinder", "center": [0.25, 0.85, 0.25], "radius": 0.08, "height": 0.1, "axis": "y", "velocity": [0, -2, 0]}],
      "output": {"fps": 30}})", "flux.json", {});
    Simulation sim(s);
    sim.measure();
    r.row({0, 0, 0});
    double worst = 0;
    while (sim.time() < 3.0 - 1e-9) {
        const FrameStats f = sim.advance_frame();
        const double out = f.liquid_volume - kPi * radius * radius * h, expected = kPi * radius * radius * v * f.time;
        r.row({f.time, out, expected});
        if (std::abs(f.time - std::round(f.time)) < 1e-9) {
            const double err = out / expected - 1;
            worst = std::max(worst, std::abs(err));
            r.check("t = " + num(f.time, "%.0f") + " s: volume out of the nozzle / (π r² v t) - 1", err, "0", "|·| ≤ 0.03",
                    std::abs(err) <= 0.03);
        }
    }
    r.notes.push_back("r = 0.08 m, v = 2 m/s, nozzle height 0.1 m (its own content π r² h is taken off), 24 x 48 x 24 cells");
    return r;
}

// ---------------------------------------------------------------------------------------------
// Colour diffusion: two liquids at rest side by side, red (c = 1) for x < 0.5 and blue (c = 0),
// mix by ∂c/∂t = D ∇²c: across the interface c(x, t) = ½ erfc((x - 0.5) / (2 √(D t))) (the walls
// at 0 and 1 are 5 diffusion lengths away). Red channel averaged over the particles in slabs of
// one cell, against the erf profile at 0.25, 0.5 and 1 s, at two resolutions.

Report color_diffusion() {
    Report r("color_diffusion", "Colour diffusion: a step spreading as erf");
    const double D = 0.01;
    r.columns = {"x", "c_24", "c_48", "c_exact"};
    std::vector<std::vector<double>> profiles;
    std::vector<double> errors;
    for (const int n : {24, 48}) {
        char json[700];
        std::snprintf(json, sizeof json, R"({"name": "mix", "domain": {"resolution": %d},
          "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.5, 0.5, 1], "color": [1, 0, 0]},
                      {"shape": "box", "min": [0.5, 0, 0], "max": [1, 0.5, 1], "color": [0, 0, 1]}],
          "solver": {"color_diffusion": %g}, "output": {"fps": 30}})", n, D);
        Simulation sim(io::parse_scene(json, "mix.json", {}));
        double worst = 0;
        std::vector<double> last;
        for (const double t_check : {0.25, 0.5, 1.0}) {
            while (sim.time() < t_check - 1e-9) sim.advance_frame();
            const Particles& p = sim.particles();
            const double dx = sim.grid().dx;
            std::vector<double> sum(size_t(n), 0.0), cnt(size_t(n), 0.0);
            for (size_t i = 0; i < p.size(); ++i) {
                const int slab = std::clamp(int(p.x[i] / dx), 0, n - 1);
                sum[size_t(slab)] += p.color[0][i];
                cnt[size_t(slab)] += 1;
            }
            last.assign(size_t(n), 0.0);
            for (int k = 0; k < n; ++k) {
                const double x = (k + 0.5) * dx, exact = 0.5 * std::erfc((x - 0.5) / (2 * std::sqrt(D * sim.time())));
                last[size_t(k)] = cnt[size_t(k)] > 0 ? sum[size_t(k)] / cnt[size_t(k)] : NAN;
                if (cnt[size_t(k)] > 0) worst = std::max(worst, std::abs(last[size_t(k)] - exact));
            }
        }
        errors.push_back(worst);
        r.check(std::to_string(n) + "³: max |c - ½ erfc((x - ½) / 2√(Dt))| at 0.25, 0.5, 1 s", worst, "0", "≤ 0.05", worst <= 0.05);
        profiles.push_back(last);
    }
    r.report("error ratio 24³ / 48³ (2: first order, 4: second)", errors[0] / errors[1], "");
    for (int k = 0; k < 48; ++k) {
        const double x = (k + 0.5) / 48;
        r.row({x, profiles[0][size_t(k / 2)], profiles[1][size_t(k)], 0.5 * std::erfc((x - 0.5) / (2 * std::sqrt(D * 1.0)))});
    }
    r.notes.push_back("D = 0.01 m²/s: the diffusion length √(D t) is 0.1 m at 1 s, 2.4 and 4.8 cells");
    return r;
}


// ---------------------------------------------------------------------------------------------
// Viscosity (stages/viscosity.h).

/// Least-squares slope of y(t).
double slope(const std::vector<double>& t, const std::vector<double>& y) {
    const double n = double(t.size());
    double st = 0, sy = 0, stt = 0, sty = 0;
    for (size_t i = 0; i < t.size(); ++i) {
        st += t[i]; sy += y[i]; stt += t[i] * t[i]; sty += t[i] * y[i];
    }
    return (n * sty - st * sy) / (n * stt - st * st);
}

/// The sloshing case's first mode damped by viscosity: the amplitude falls as exp(−2νk²t)
/// (Lamb §348: only the surface dissipates a potential flow over free-slip walls, at any depth).
/// The solver's own damping is measured by the same run without viscosity and taken off.
Report viscous_sloshing() {
    Report r("viscous_sloshing", "A standing wave damped by viscosity: decay rate against 2νk²");
    // The surface lies inside a cell (24.3 cells deep), not on a face.
    const double L = 1.0, h = 0.507, a = 0.02, gacc = 9.81, k = kPi / L, rho = 1000;
    const double omega = std::sqrt(gacc * k * std::tanh(k * h)), T = 2 * kPi / omega;
    const double duration = 3.2 * T;
    // Held with the particle level set as the surface (surface_tolerance 0), whose own damping
    // is small; the tracked surface's (the default) is reported: it damps this wave by itself
    // about 20 times as fast.
    struct Run { double nu, tolerance; };
    const std::vector<Run> runs = {{0.0, 0.0}, {1e-3, 0.0}, {1e-2, 0.0}, {0.0, 0.5}, {1e-2, 0.5}};
    r.columns = {"t", "x_cm_nu0", "x_cm_nu1e-3", "x_cm_nu1e-2", "x_cm_nu0_tracked", "x_cm_nu1e-2_tracked"};
    std::vector<std::vector<double>> xs(runs.size());
    std::vector<double> ts, rates;
    for (size_t q = 0; q < runs.size(); ++q) {
        const Run& run = runs[q];
        // Started flat, moving in the first mode alone: the potential flow φ = B cos(kx) cosh(ky)
        // (y from the floor) whose surface rises by a at the walls a quarter period later.
        const std::string text = R"({"name": "sloshing", "domain": {"min": [0, 0, 0], "max": [1, 0.75, 0.0625], "resolution": [64, 48, 4]},
          "solver": {"transfer": "apic", "level_set": {"surface_tolerance": )" + num(run.tolerance, "%g") + R"(}},
          "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [1, )" + num(h, "%.17g") + R"(, 0.0625], "viscosity": )" +
                                 num(run.nu * rho, "%.17g") + R"(}],
          "output": {"fps": 60}})";
        Simulation sim(io::parse_scene(text, "viscous_sloshing.json"));
        {
            const double B = a * omega / (k * std::sinh(k * h));
            Particles& p = sim.particles();
            for (size_t i = 0; i < p.size(); ++i) {
                const double x = p.x[i], y = p.y[i];
                const double c = std::cos(k * x), sn = std::sin(k * x), ch = std::cosh(k * y), sh = std::sinh(k * y);
                p.vx[i] = float(-B * k * sn * ch);
                p.vy[i] = float(B * k * c * sh);
                if (p.affine_enabled()) {
                    p.affine[0][i] = float(-B * k * k * c * ch);
                    p.affine[1][i] = float(-B * k * k * sn * sh);
                    p.affine[3][i] = float(-B * k * k * sn * sh);
                    p.affine[4][i] = float(B * k * k * c * ch);
                }
            }
        }
        ts.clear();
        auto sample = [&] {
            const Particles& p = sim.particles();
            double sx = 0;
            for (size_t i = 0; i < p.size(); ++i) sx += p.x[i];
            ts.push_back(sim.time());
            xs[q].push_back(sx / double(p.size()));
        };
        sample();
        while (sim.time() < duration) {
            sim.advance_frame();
            sample();
        }
        const Sloshing m = measure_sloshing(ts, xs[q]);
        const double rate = -std::log(m.decay) / m.period;  // amplitude decay rate, 1/s
        rates.push_back(rate);
        const std::string label = "ν = " + num(run.nu, "%g") + " m²/s" + (run.tolerance > 0 ? ", tracked surface" : "");
        r.report(label + ": amplitude decay rate", rate, run.nu == 0 ? "the solver's own" : num(2 * run.nu * k * k) + " + the solver's", "1/s");
        r.report(label + ": period", m.period, num(T) + " s (inviscid)", "s");
        if (run.nu == 0) continue;
        const double own = run.tolerance > 0 ? rates[3] : rates[0];
        const double viscous = rate - own, expected = 2 * run.nu * k * k;
        if (run.nu >= 1e-2 && run.tolerance == 0)
            r.check(label + ": viscous part (rate − inviscid rate)", viscous, num(expected) + " 1/s (2νk²)", "within 15 %",
                    std::abs(viscous / expected - 1) <= 0.15, "1/s");
        else
            r.report(label + ": viscous part (rate − inviscid rate)", viscous, num(expected) + " 1/s (2νk²)", "1/s");
    }
    for (size_t i = 0; i < ts.size(); ++i) {
        std::vector<double> row = {ts[i]};
        for (const auto& x : xs) row.push_back(i < x.size() ? x[i] : NAN);
        r.row(row);
    }
    r.notes.push_back("APIC, 64 × 48 × 4 cells, L = 1 m, h = 0.507 m, k = π/L, started flat in the first mode's potential flow "
                      "(amplitude 2 cm at the walls); the rate is −ln(amplitude ratio per period) / period. Held with the particle "
                      "level set as the surface; with the tracked surface (the default) the wave's own damping is far larger and "
                      "the viscous part is only reported");
    return r;
}

/// The Taylor–Green cell u = A sin(πx/L) cos(πy/L), v = −A cos(πx/L) sin(πy/L) fills a closed
/// free-slip box without gravity: an exact Navier–Stokes solution there, whose velocity decays
/// as exp(−2νπ²t/L²).
Report taylor_green() {
    Report r("taylor_green", "Viscous decay of a Taylor–Green cell in a closed box, against exp(−2νπ²t/L²)");
    const double L = 1.0, A = 0.05, rho = 1000, duration = 2.0;
    const std::vector<double> nus = {5e-3, 2e-2, 5e-2};
    r.columns = {"t", "A_nu5e-3", "A_nu2e-2", "A_nu5e-2"};
    std::vector<std::vector<double>> amps(nus.size());
    std::vector<double> ts;
    for (size_t q = 0; q < nus.size(); ++q) {
        const std::string text = R"({"name": "taylor_green", "domain": {"min": [0, 0, 0], "max": [1, 1, 0.0625], "resolution": [64, 64, 4]},
          "gravity": [0, 0, 0], "solver": {"transfer": "apic"},
          "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [1, 1, 0.0625], "viscosity": )" + num(nus[q] * rho, "%.17g") + R"(}],
          "output": {"fps": 60}})";
        Scene s = io::parse_scene(text, "taylor_green.json");
        Simulation sim(s);
        Particles& p = sim.particles();
        for (size_t i = 0; i < p.size(); ++i) {
            const double x = p.x[i], y = p.y[i];
            p.vx[i] = float(A * std::sin(kPi * x / L) * std::cos(kPi * y / L));
            p.vy[i] = float(-A * std::cos(kPi * x / L) * std::sin(kPi * y / L));
            // APIC: the affine part of the field, so the first transfer carries it exactly.
            if (p.affine_enabled()) {
                const double c = kPi / L;
                p.affine[0][i] = float(A * c * std::cos(c * x) * std::cos(c * y));
                p.affine[1][i] = float(-A * c * std::sin(c * x) * std::sin(c * y));
                p.affine[3][i] = float(A * c * std::sin(c * x) * std::sin(c * y));
                p.affine[4][i] = float(-A * c * std::cos(c * x) * std::cos(c * y));
            }
        }
        // The amplitude from the kinetic energy: KE = ρ A² V / 4 for this field.
        const double V = L * L * 0.0625;
        auto amplitude = [&] { return std::sqrt(4 * kinetic_energy(sim.particles(), sim.particle_mass()) / (rho * V)); };
        ts = {0.0};
        amps[q] = {amplitude()};
        std::vector<double> logs = {std::log(amps[q][0])};
        while (sim.time() < duration - 1e-9) {
            sim.advance_frame();
            ts.push_back(sim.time());
            amps[q].push_back(amplitude());
            logs.push_back(std::log(amps[q].back()));
        }
        const double rate = -slope(ts, logs), expected = 2 * nus[q] * kPi * kPi / (L * L);
        r.check("ν = " + num(nus[q], "%g") + " m²/s: decay rate of the velocity", rate, num(expected) + " 1/s (2νπ²/L²)",
                "within 2 %", std::abs(rate / expected - 1) <= 0.02, "1/s");
    }
    for (size_t i = 0; i < ts.size(); ++i) r.row({ts[i], amps[0][i], amps[1][i], amps[2][i]});
    r.notes.push_back("APIC, 64 × 64 × 4 cells, L = 1 m, A = 0.05 m/s, 2 s at 60 frames/s (one substep each: backward "
                      "Euler's rate ln(1 + λΔt)/Δt is 0.8 % under λ at ν = 0.05); the rate is the least-squares slope of −ln A(t), "
                      "A from the particles' kinetic energy (ρA²V/4)");
    return r;
}

/// A 0.1 m cube of liquid (20 cells) released on the floor: how far its top sags in 0.5 s at
/// three viscosities, against the Stokes estimate of the slump rate ρga/(6μ).
Report viscous_slump() {
    Report r("viscous_slump", "A cube slumping on the floor: sag in 0.5 s against the Stokes estimate");
    const double a = 0.1, rho = 1000, gacc = 9.81, duration = 0.5;
    const std::vector<double> mus = {1000, 10, 0};
    r.columns = {"t", "H_mu1000", "H_mu10", "H_mu0"};
    std::vector<std::vector<double>> hs(mus.size());
    std::vector<double> ts;
    for (size_t q = 0; q < mus.size(); ++q) {
        const std::string text = R"({"name": "slump", "domain": {"min": [0, 0, 0], "max": [0.3, 0.15, 0.3], "resolution": [60, 30, 60]},
          "solver": {"transfer": "apic"},
          "liquids": [{"shape": "box", "min": [0.1, 0, 0.1], "max": [0.2, 0.1, 0.2], "viscosity": )" + num(mus[q], "%.17g") + R"(}],
          "output": {"fps": 40}})";
        Simulation sim(io::parse_scene(text, "viscous_slump.json"));
        // The top: the 99th percentile of the heights of the particles over the cube's middle
        // (a tenth of its width either way), robust to a stray particle.
        auto top = [&] {
            const Particles& p = sim.particles();
            std::vector<float> y;
            for (size_t i = 0; i < p.size(); ++i)
                if (std::abs(p.x[i] - 0.15) < 0.01 && std::abs(p.z[i] - 0.15) < 0.01) y.push_back(p.y[i]);
            if (y.empty()) return 0.0;
            std::sort(y.begin(), y.end());
            return double(y[size_t(0.99 * double(y.size() - 1))]);
        };
        ts = {0.0};
        hs[q] = {top()};
        while (sim.time() < duration - 1e-9) {
            sim.advance_frame();
            ts.push_back(sim.time());
            hs[q].push_back(top());
        }
        const double sag = 1 - hs[q].back() / hs[q].front();
        const std::string label = "μ = " + num(mus[q], "%g") + " Pa·s";
        const double stokes = mus[q] > 0 ? 1 - std::exp(-rho * gacc * a / (6 * mus[q]) * duration) : 1.0;
        const std::string estimate = mus[q] > 0 ? num(100 * stokes, "%.3g") + " % (Stokes)" : "flat";
        if (mus[q] >= 1000) r.check(label + ": sag of the top in 0.5 s", 100 * sag, estimate, "< 15 %", sag < 0.15, "%");
        else if (mus[q] > 0) r.check(label + ": sag of the top in 0.5 s", 100 * sag, estimate, "> 30 %", sag > 0.30, "%");
        else r.report(label + ": sag of the top in 0.5 s (it collapses, reaches the walls and sloshes)", 100 * sag, estimate, "%");
    }
    for (size_t i = 0; i < ts.size(); ++i) r.row({ts[i], hs[0][i], hs[1][i], hs[2][i]});
    r.notes.push_back("APIC, 60 × 30 × 60 cells (dx = 5 mm); the top is the 99th percentile of the particle heights within 1 cm of "
                      "the cube's axis; Stokes: the height falls as exp(−ρga t / (6μ)), a = 0.1 m");
    return r;
}

// ---------------------------------------------------------------------------------------------
// Surface tension (stages/surface_tension.h).

/// A drop at rest without gravity: the pressure inside is the Laplace pressure 2σ/R, and what
/// moves are only the parasitic currents of the discrete curvature.
Report laplace_pressure() {
    Report r("laplace_pressure", "A drop at rest: the Laplace pressure 2σ/R, and the parasitic currents");
    const double R = 0.01, sigma = 0.0728, rho = 1000, duration = 0.2;
    r.columns = {"t", "p_8", "p_16", "u_8", "u_16", "u_8_pic", "u_16_pic"};
    const double expected = 2 * sigma / R, ucap = std::sqrt(sigma / (rho * R));
    struct Run { int cells; const char* transfer; };
    const std::vector<Run> runs = {{8, "flip"}, {16, "flip"}, {8, "pic"}, {16, "pic"}};
    std::vector<std::vector<double>> ps(runs.size()), us(runs.size());
    std::vector<double> ts;
    for (size_t q = 0; q < runs.size(); ++q) {
        const int cells = runs[q].cells;
        const bool pic = std::string(runs[q].transfer) == "pic";
        const double dx = R / cells;
        const int n = 2 * cells + 16;
        const double L = n * dx, c = L / 2 + 0.37 * dx;  // the centre off the lattice
        char text[768];
        std::snprintf(text, sizeof text, R"({"name": "laplace", "domain": {"min": [0, 0, 0], "max": [%.17g, %.17g, %.17g], "resolution": %d},
          "gravity": [0, 0, 0], "solver": {"surface_tension": %.17g, "transfer": "%s"},
          "liquids": [{"shape": "sphere", "center": [%.17g, %.17g, %.17g], "radius": %.17g}],
          "output": {"fps": 100}})", L, L, L, n, sigma, runs[q].transfer, c, c, c, R);
        Simulation sim(io::parse_scene(text, "laplace.json"));
        ts = {0.0};
        ps[q] = {0.0};
        us[q] = {0.0};
        double umax = 0;
        std::vector<double> late;
        while (sim.time() < duration - 1e-9) {
            const FrameStats f = sim.advance_frame();
            const Array3<float> p = sim.pressure();
            // The mean over the cells more than two cells inside the tracked surface.
            double sum = 0;
            size_t count = 0;
            const Array3<float>& phi = sim.surface_phi();
            for (size_t i = 0; i < p.count(); ++i)
                if (phi[i] < -2 * dx) {
                    sum += p[i];
                    ++count;
                }
            const double mean = count ? sum / double(count) : 0.0;
            ts.push_back(sim.time());
            ps[q].push_back(mean);
            us[q].push_back(f.max_speed);
            umax = std::max(umax, f.max_speed);
            if (sim.time() > duration / 2) late.push_back(mean);
        }
        double mean = 0;
        for (double v : late) mean += v / double(late.size());
        const std::string label = "R = " + std::to_string(cells) + " cells" + (pic ? ", PIC" : "");
        if (!pic) {
            r.check(label + ": mean pressure inside (second half)", mean, num(expected) + " Pa (2σ/R)", "within 5 %",
                    std::abs(mean / expected - 1) <= 0.05, "Pa");
            r.check(label + ": largest particle speed (parasitic)", umax, "0", "≤ 0.2 √(σ/ρR) = " + num(0.2 * ucap, "%.3g") + " m/s",
                    umax <= 0.2 * ucap, "m/s");
        } else {
            r.report(label + ": mean pressure inside (second half)", mean, num(expected) + " Pa (2σ/R)", "Pa");
            r.report(label + ": largest particle speed (parasitic)", umax, "0", "m/s");
        }
        r.report(label + ": that speed over √(σ/ρR)", umax / ucap, "0");
        r.report(label + ": capillary number μ u / σ of that speed, for water (μ = 1e-3 Pa·s)", 1e-3 * umax / sigma, "0");
    }
    for (size_t i = 0; i < ts.size(); ++i) r.row({ts[i], ps[0][i], ps[1][i], us[0][i], us[1][i], us[2][i], us[3][i]});
    r.notes.push_back("R = 1 cm, σ = 0.0728 N/m, ρ = 1000 kg/m³, no gravity, 0.2 s, FLIP 0.95 (held) and PIC (reported); the "
                      "capillary velocity scale √(σ/ρR) = " + num(ucap, "%.3g") + " m/s. The bound on the parasitic speed: a drop "
                      "wobbling in its l = 2 mode with amplitude δ moves at δ ω₂ = δ √8 √(σ/ρR) / R, so 0.2 √(σ/ρR) is a wobble "
                      "of 7 % of R, under a cell at either resolution");
    return r;
}


/// A drop started as a slightly stretched ellipsoid (its l = 2 mode) oscillates with Rayleigh's
/// period 2π √(ρR³ / (8σ)).
Report rayleigh_oscillation() {
    Report r("rayleigh_oscillation", "A drop's l = 2 oscillation against Rayleigh's period");
    const double R = 0.01, sigma = 0.0728, rho = 1000, eps = 0.08;
    const double T = 2 * kPi * std::sqrt(rho * R * R * R / (8 * sigma)), duration = 3.2 * T;
    r.columns = {"t", "elongation_8", "elongation_12"};
    std::vector<std::vector<double>> es(2);
    std::vector<double> ts;
    int q = 0;
    for (const int cells : {8, 12}) {
        const double dx = R / cells;
        const int n = 2 * cells + 16;
        const double L = n * dx, c = L / 2 + 0.37 * dx;
        // Stretched along y by 1 + ε and squeezed across by 1 − ε/2 (the same volume to first order).
        char text[768];
        std::snprintf(text, sizeof text, R"({"name": "rayleigh", "domain": {"min": [0, 0, 0], "max": [%.17g, %.17g, %.17g], "resolution": %d},
          "gravity": [0, 0, 0], "solver": {"surface_tension": %.17g, "seed": %s},
          "liquids": [{"shape": "ellipsoid", "center": [%.17g, %.17g, %.17g], "radii": [%.17g, %.17g, %.17g]}],
          "output": {"fps": 400}})", L, L, L, n, sigma, "1", c, c, c, R * (1 - eps / 2), R * (1 + eps), R * (1 - eps / 2));
        Simulation sim(io::parse_scene(text, "rayleigh.json"));
        // The elongation: <(y − ȳ)²> − (<(x − x̄)²> + <(z − z̄)²>) / 2 over the particles.
        auto elongation = [&] {
            const Particles& p = sim.particles();
            double mx = 0, my = 0, mz = 0;
            for (size_t i = 0; i < p.size(); ++i) { mx += p.x[i]; my += p.y[i]; mz += p.z[i]; }
            const double N = double(p.size());
            mx /= N; my /= N; mz /= N;
            double sx = 0, sy = 0, sz = 0;
            for (size_t i = 0; i < p.size(); ++i) {
                sx += (p.x[i] - mx) * (p.x[i] - mx);
                sy += (p.y[i] - my) * (p.y[i] - my);
                sz += (p.z[i] - mz) * (p.z[i] - mz);
            }
            return (sy - 0.5 * (sx + sz)) / N;
        };
        ts = {0.0};
        es[size_t(q)] = {elongation()};
        while (sim.time() < duration - 1e-9) {
            sim.advance_frame();
            ts.push_back(sim.time());
            es[size_t(q)].push_back(elongation());
        }
        const Sloshing m = measure_sloshing(ts, es[size_t(q)]);
        const std::string label = "R = " + std::to_string(cells) + " cells";
        if (cells >= 12)
            r.check(label + ": period", m.period, num(T) + " s (Rayleigh)", "within 5 %",
                    std::abs(m.period / T - 1) <= 0.05 && m.crossings >= 5, "s");
        else
            r.report(label + ": period", m.period, num(T) + " s (Rayleigh)", "s");
        r.report(label + ": amplitude ratio per period", m.decay, "1 (inviscid)");
        ++q;
    }
    for (size_t i = 0; i < ts.size(); ++i) r.row({ts[i], es[0][i], i < es[1].size() ? es[1][i] : NAN});
    r.notes.push_back("R = 1 cm, σ = 0.0728 N/m, ρ = 1000 kg/m³, no gravity, FLIP 0.95, started as an ellipsoid stretched by 8 %; "
                      "the period from the zero crossings of the elongation <y²> − (<x²> + <z²>)/2 about its least-squares line");
    return r;
}

// ---------------------------------------------------------------------------------------------
// Rigid bodies (geometry/rigid_body.h, stages/bodies.h): Archimedes in a 0.4 m tank at 32³.

/// A cube's tilt: the angle (degrees) between the world's y axis and the nearest of the cube's
/// own axes (a quarter turn is upright again).
double tilt_degrees(const RigidBodyState& s) {
    const Mat3 R = rotation_of(s.q);
    const double c = std::max({std::abs(R.m[1][0]), std::abs(R.m[1][1]), std::abs(R.m[1][2])});
    return std::acos(std::clamp(c, -1.0, 1.0)) * 180.0 / kPi;
}

Report floating_bodies() {
    Report r("floating_bodies", "Rigid bodies float at their Archimedes drafts");
    r.columns = {"t", "ball_0.5", "ball_0.25", "ball_2", "box_0.5", "cube_tilt"};
    const double L = 0.4, h0 = 0.2, A = L * L, R = 0.05;
    // Each case: its obstacle, the centre height it should settle at, and the seconds it runs.
    struct Body { std::string what, obstacle; double expect; };
    const double Vb = 4.0 / 3.0 * kPi * R * R * R;
    auto level = [&](double submerged) { return h0 + submerged / A; };
    auto ball = [&](double rho, double y) {
        return R"({"shape": "sphere", "center": [0.2, )" + num(y, "%.6g") + R"(, 0.2], "radius": 0.05, "motion": {"type": "rigid", "density": )" +
               num(rho, "%g") + "}}";
    };
    // The cap of a quarter-density ball: its centre 0.347 R above the water (a quarter of its volume under).
    const std::vector<Body> bodies = {
        {"ball, ρ_w/2: centre at the level", ball(500, level(0.5 * Vb) + 0.01), level(0.5 * Vb)},
        {"ball, ρ_w/4: centre 0.347 R above the level", ball(250, level(0.25 * Vb) + 0.347 * R + 0.01), level(0.25 * Vb) + 0.347 * R},
        {"ball, 2 ρ_w, dropped: rests on the floor", ball(2000, 0.3), R},
        {"flat box 2:1:2, ρ_w/2: centre at the level",
         R"({"shape": "box", "min": [0.14, 0.1927, 0.14], "max": [0.26, 0.2527, 0.26], "motion": {"type": "rigid", "density": 500}})",
         level(0.5 * 0.12 * 0.06 * 0.12)}};
    // The liquid is seeded around the body's part below the still level, so the level it settles
    // to is h0 + (V_sub − V_sub,0)/A, V_sub,0 that part (midpoint samples of the shape).
    auto below = [&](const Scene& sc) {
        const Shape& sh = sc.obstacles[0].shape;
        Vec3d lo, hi;
        sh.bounds(lo, hi);
        const int n = 96;
        const Vec3d d = (hi - lo) / double(n);
        double v = 0;
        for (int k = 0; k < n; ++k)
            for (int j = 0; j < n; ++j)
                for (int i = 0; i < n; ++i) {
                    const Vec3d p = lo + Vec3d((i + 0.5) * d.x, (j + 0.5) * d.y, (k + 0.5) * d.z);
                    if (p.y < h0 && sh.contains(p)) v += d.x * d.y * d.z;
                }
        return v;
    };
    std::vector<std::vector<double>> ys(bodies.size() + 1);
    std::vector<double> means;
    for (size_t b = 0; b <= bodies.size(); ++b) {
        const bool cube = b == bodies.size();
        const std::string obstacle = cube ? std::string(R"({"shape": "box", "min": [0.16, 0.16, 0.16], "max": [0.24, 0.24, 0.24], "rotate": [0, 0, 5],
                                                  "motion": {"type": "rigid", "density": 500}})")
                                          : bodies[b].obstacle;
        const Scene scene = io::parse_scene(R"({"domain": {"min": [0,0,0], "max": [0.4,0.4,0.4], "resolution": 32},
            "liquids": [{"shape": "box", "min": [0,0,0], "max": [0.4,0.2,0.4]}], "obstacles": [)" + obstacle + R"(],
            "output": {"fps": 30, "frames": 90}})", "bodies.json");
        const double start_below = below(scene);
        Simulation sim(scene);
        double sum = 0;
        int n = 0;
        for (int f = 1; f <= 90; ++f) {
            sim.advance_frame();
            const RigidBodyState& st = sim.bodies()[0].state;
            ys[b].push_back(cube ? tilt_degrees(st) : st.x.y);
            if (f > 60) { sum += cube ? tilt_degrees(st) : st.x.y; ++n; }
        }
        means.push_back(sum / n);
        if (cube) {
            r.check("cube, ρ_w/2, started 5° off upright: its tilt, 2-3 s mean", means.back(), "> 20° (upright is unstable)", "> 20", means.back() > 20,
                    "°");
        } else {
            const double expect = b == 2 ? bodies[b].expect : bodies[b].expect - start_below / A;
            const double err = (means.back() - expect) / R;
            if (b == 3) {
                // A flat bottom between cell centres feels the pressure of the centre above it
                // (first order in dx): this box's offset happens to be a good one (0.002 R), the
                // boxes of scenes/floating_boxes.json float up to half a cell low, so reported; and
                // held upright.
                r.report(bodies[b].what + ": (centre − expected)/R, 2-3 s mean", err, "0 (centre " + num(expect, "%.4f") + " m)");
                const double t = tilt_degrees(sim.bodies()[0].state);
                r.check("flat box 2:1:2, ρ_w/2: its tilt at 3 s", t, "0 (upright is stable)", "< 5", t < 5, "°");
            } else {
                r.check(bodies[b].what + ": (centre − expected)/R, 2-3 s mean", err, "0 (centre " + num(expect, "%.4f") + " m)",
                        "|·| ≤ 0.1", std::abs(err) <= 0.1);
            }
        }
    }
    // Dropped from 10 cm above the water (reported: the tank still sloshes at 3 s).
    for (const double rho : {500.0, 250.0}) {
        Simulation sim(io::parse_scene(R"({"domain": {"min": [0,0,0], "max": [0.4,0.4,0.4], "resolution": 32},
            "liquids": [{"shape": "box", "min": [0,0,0], "max": [0.4,0.2,0.4]}], "obstacles": [)" + ball(rho, 0.3) + R"(],
            "output": {"fps": 30, "frames": 90}})", "drop.json"));
        double sum = 0;
        for (int f = 1; f <= 90; ++f) {
            sim.advance_frame();
            if (f > 60) sum += sim.bodies()[0].state.x.y;
        }
        const double expect = rho == 500 ? level(0.5 * Vb) : level(0.25 * Vb) + 0.347 * R;
        r.report("ball, ρ_w" + std::string(rho == 500 ? "/2" : "/4") + ", dropped from 10 cm: (centre − expected)/R, 2-3 s mean",
                 (sum / 30 - expect) / R, "0 (centre " + num(expect, "%.4f") + " m)");
    }
    for (int f = 0; f < 90; ++f) r.row({(f + 1) / 30.0, ys[0][size_t(f)], ys[1][size_t(f)], ys[2][size_t(f)], ys[3][size_t(f)], ys[4][size_t(f)]});
    r.notes.push_back("0.4 m tank filled to 0.2 m, 32³ (a 5 cm ball is 4 cells in radius), FLIP 0.95; each body starts 1 cm above "
                      "its draft (the heavy ball 10 cm above the water); the liquid is seeded around the part of it below 0.2 m, so the level "
                      "rises by what it submerges beyond that, over the tank's area. R = 5 cm for all (the box is 6 cm tall).");
    return r;
}

/// Momentum shared by a body and a free ball of liquid in zero gravity (APIC).
Report body_momentum() {
    Report r("body_momentum", "A body moving through a free ball of liquid: momentum is conserved");
    r.columns = {"t", "P_total", "P_liquid", "P_body"};
    Simulation sim(io::parse_scene(R"({"domain": {"min": [0,0,0], "max": [0.4,0.4,0.4], "resolution": 32},
        "gravity": [0,0,0], "solver": {"transfer": "apic"},
        "liquids": [{"shape": "sphere", "center": [0.2,0.2,0.2], "radius": 0.12}],
        "obstacles": [{"shape": "sphere", "center": [0.15,0.2,0.2], "radius": 0.04,
                       "motion": {"type": "rigid", "density": 1000, "velocity": [0.04, 0.01, 0]}}],
        "output": {"fps": 30, "frames": 30}})", "momentum.json"));
    const double m = sim.particle_mass(), mb = sim.scene().obstacles[0].motion.rigid.mass.mass;
    auto liquid = [&] { return test::momentum(std::as_const(sim).particles(), m); };
    const Vec3d p0 = liquid() + sim.bodies()[0].state.v * mb;
    r.row({0, length(p0), 0, length(p0)});
    Vec3d p1;
    for (int f = 1; f <= 30; ++f) {
        sim.advance_frame();
        const Vec3d pl = liquid(), pb = sim.bodies()[0].state.v * mb;
        if (f == 1) p1 = pl + pb;
        r.row({f / 30.0, length(pl + pb), length(pl), length(pb)});
        if (f == 30) {
            r.check("|P(1 s) − P(0)| / |P(0)|", length(pl + pb - p0) / length(p0), "0", "≤ 0.01", length(pl + pb - p0) <= 0.01 * length(p0));
            r.check("|P(1 s) − P(1/30 s)| / |P(1/30 s)| (after the sudden start)", length(pl + pb - p1) / length(p1), "0", "≤ 0.01",
                    length(pl + pb - p1) <= 0.01 * length(p1));
            r.report("the liquid's share of the momentum at 1 s", length(pl) / length(pl + pb), "1/3 (added mass ½ ρ V)");
        }
    }
    // Two variants, reported: the same with FLIP 0.95, and a smaller ball entering the liquid
    // from outside at 10 cm/s (through the free surface, where the ghost fluid's surface faces
    // hold only θ of a face's liquid).
    struct Variant {
        const char* what;
        const char* solver;
        const char* body;
    };
    for (const Variant& v : {Variant{"the same with FLIP 0.95", R"("transfer": "flip", "flip_ratio": 0.95)",
                                     R"("center": [0.15,0.2,0.2], "radius": 0.04, "motion": {"type": "rigid", "density": 1000, "velocity": [0.04, 0.01, 0]})"},
                             Variant{"a 3 cm ball entering the liquid from outside at 10 cm/s (APIC)", R"("transfer": "apic")",
                                     R"("center": [0.04,0.2,0.2], "radius": 0.03, "motion": {"type": "rigid", "density": 1000, "velocity": [0.1, 0, 0]})"}}) {
        Simulation other(io::parse_scene(std::string(R"({"domain": {"min": [0,0,0], "max": [0.4,0.4,0.4], "resolution": 32},
            "gravity": [0,0,0], "solver": {)") + v.solver + R"(},
            "liquids": [{"shape": "sphere", "center": [0.2,0.2,0.2], "radius": 0.12}],
            "obstacles": [{"shape": "sphere", )" + v.body + R"(}],
            "output": {"fps": 30, "frames": 30}})", "momentum_variant.json"));
        const double mo = other.scene().obstacles[0].motion.rigid.mass.mass;
        auto total = [&] { return test::momentum(std::as_const(other).particles(), m) + other.bodies()[0].state.v * mo; };
        const Vec3d q0 = total();
        for (int f = 0; f < 30; ++f) other.advance_frame();
        r.report(std::string(v.what) + ": |P(1 s) − P(0)| / |P(0)|", length(total() - q0) / length(q0), "0");
    }
    r.notes.push_back("A neutrally buoyant 4 cm ball set moving at 4.1 cm/s inside a free 12 cm ball of liquid, zero gravity, APIC, 32³. "
                      "Each body pays what the particles beside it received (docs/method.md): before that, the sudden start lost 1.3 %, "
                      "the FLIP 0.95 run 5.7 % over the second and a body entering the liquid from outside about 25 %.");
    return r;
}

/// Friction on a 30° slope: how far a released block's front runs in 0.5 s.
Report friction_slope() {
    Report r("friction_slope", "Friction: a liquid block on a 30° slope");
    r.columns = {"friction", "run_out"};
    double free = 0;
    for (const double f : {0.0, 0.25, 0.5, 1.0}) {
        Simulation sim(io::parse_scene(R"({"domain": {"min": [0,0,0], "max": [2,0.7,0.1], "resolution": [160,56,8], "friction": )" + num(f, "%g") + R"(},
            "liquids": [{"shape": "box", "min": [0,0.4,0], "max": [0.15,0.68,0.1]}],
            "obstacles": [{"shape": "plane", "point": [0,0.6,0], "normal": [0.5,0.8660254,0], "friction": )" + num(f, "%g") + R"(}],
            "output": {"fps": 30, "frames": 15}})", "slope.json"));
        const double x0 = *std::max_element(sim.particles().x.begin(), sim.particles().x.end());
        for (int k = 0; k < 15; ++k) sim.advance_frame();
        const double run = *std::max_element(sim.particles().x.begin(), sim.particles().x.end()) - x0;
        r.row({f, run});
        if (f == 0) {
            free = run;
            r.report("free slip: the front's run-out in 0.5 s", run, "–", "m");
        } else if (f == 1.0) {
            r.check("friction 1: run-out / free-slip run-out", run / free, "< 0.7", "< 0.7", run / free < 0.7);
        } else {
            r.report("friction " + num(f, "%g") + " (Coulomb coefficient " + num(f / (1 - f), "%.3g") + "): run-out / free slip", run / free,
                     f / (1 - f) > std::tan(kPi / 6) ? "small: a coefficient above tan 30° holds" : "between");
        }
    }
    r.notes.push_back("A 15 cm wide block released at the top of a plane sloping at 30° (2 m channel, 160 × 56 × 8 cells), friction on the slope "
                      "and the walls alike.");
    return r;
}

/// A submerged ball mesh that grows frame by frame (a deforming obstacle) raises the level by the
/// volume it gains over the tank's area.
Report deforming_level() {
    Report r("deforming_level", "A growing submerged mesh raises the level by the volume it gains");
    r.columns = {"t", "rise_no_correction", "rise_default", "expected"};
    const fs::path dir = fs::temp_directory_path() / "flipsim_validation_deforming";
    double v0 = 0, v1 = 0;
    std::vector<double> vol;
    for (int k = 0; k <= 45; ++k) {
        char name[64];
        std::snprintf(name, sizeof name, "meshes/ball_%04d.obj", k);
        vol.push_back(test::write_ball_obj((dir / name).string(), 0.05 + 0.03 * std::min(k, 30) / 30.0, {0.2, 0.15, 0.2}));
    }
    v0 = vol.front();
    v1 = vol.back();
    const double A = 0.4 * 0.4;
    // The tracked surface's mean height over the columns away from the ball.
    auto level = [](const Simulation& sim) { return test::mean_surface_height(sim.surface_phi(), sim.grid(), 0.2, 0.2, 0.12); };
    std::vector<std::vector<double>> rises(2);
    for (int run = 0; run < 2; ++run) {
        const std::string text = R"({"domain": {"min": [0,0,0], "max": [0.4,0.5,0.4], "resolution": 32},
            "liquids": [{"shape": "box", "min": [0,0,0], "max": [0.4,0.3,0.4]}],
            "obstacles": [{"shape": "mesh", "path": "meshes/ball_{frame:04d}.obj"}],
            "solver": {"volume_correction": )" + std::string(run == 0 ? "false" : "true") + R"(},
            "output": {"fps": 30, "frames": 45}})";
        std::ofstream((dir / "s.json").string()) << text;
        Simulation sim(io::load_scene_file((dir / "s.json").string()));
        const double l0 = level(sim);
        for (int f = 1; f <= 45; ++f) {
            sim.advance_frame();
            rises[size_t(run)].push_back(level(sim) - l0);
        }
    }
    const double expect = (v1 - v0) / A;
    for (int f = 0; f < 45; ++f)
        r.row({(f + 1) / 30.0, rises[0][size_t(f)], rises[1][size_t(f)], (vol[size_t(f + 1)] - v0) / A});
    r.check("level rise at 1.5 s, volume correction off: (rise − expected)/expected", (rises[0].back() - expect) / expect,
            "0 (" + num(expect * 1000, "%.3g") + " mm)", "|·| ≤ 0.03", std::abs(rises[0].back() - expect) <= 0.03 * expect);
    r.check("the same with the default volume correction", (rises[1].back() - expect) / expect, "0", "|·| ≤ 0.03",
            std::abs(rises[1].back() - expect) <= 0.03 * expect);
    r.notes.push_back("A UV-sphere mesh (16 × 32) growing from 5 to 8 cm in radius over 1 s, then held, centred 15 cm under a 0.3 m deep "
                      "pool in a 0.4 m square tank, 32³; expected (V₁ − V₀)/A with the meshes' polyhedral volumes. The solver's solid grows "
                      "0.6 % less (the 4³ samples of the mesh's distance grid); with the correction the tracked surface holds its own "
                      "volume, which its advection took before (docs/method.md).");
    return r;
}

/// Viscous stress on rigid bodies: a ball sinking through a viscous liquid at its Stokes speed,
/// and a body that a viscous free ball of liquid carries along with the total momentum held.
Report viscous_body() {
    Report r("viscous_body", "Viscous stress acts on rigid bodies: Stokes sinking, momentum shared");
    r.columns = {"t", "v_mu20", "v_mu40", "P_total", "v_body", "v_common"};
    const double R = 0.02, drho = 1000, g = 9.81;
    std::vector<std::vector<double>> speeds;
    std::vector<double> terminal;
    for (const double mu : {20.0, 40.0}) {
        Simulation sim(io::parse_scene(R"({"domain": {"min": [0,0,0], "max": [0.2,0.2,0.2], "resolution": 32},
            "liquids": [{"shape": "box", "min": [0,0,0], "max": [0.2,0.18,0.2], "viscosity": )" + num(mu, "%g") + R"(}],
            "obstacles": [{"shape": "sphere", "center": [0.1,0.12,0.1], "radius": 0.02,
                           "motion": {"type": "rigid", "density": 2000, "fixed_axes": ["x","z"], "fixed_rotation": true}}],
            "output": {"fps": 20, "frames": 10}})", "stokes.json"));
        std::vector<double> v{0.0};
        double sum = 0;
        for (int f = 1; f <= 10; ++f) {
            sim.advance_frame();
            v.push_back(-sim.bodies()[0].state.v.y);
            if (f > 5) sum += v.back();
        }
        speeds.push_back(v);
        terminal.push_back(sum / 5);
        const double stokes = 2.0 / 9.0 * drho * g * R * R / mu;
        r.report("sinking speed at μ = " + num(mu, "%g") + " Pa·s, 0.3-0.5 s mean, over Stokes' 2Δρ g R²/(9μ)", terminal.back() / stokes,
                 "1 unbounded; the walls lower it, first-order grid error raises it");
    }
    r.check("speed at μ = 20 over speed at μ = 40 (Stokes: drag ∝ μ U, whatever the walls)", terminal[0] / terminal[1], "2",
            "within 10 %", std::abs(terminal[0] / terminal[1] - 2.0) <= 0.2);
    // Zero gravity: a body set moving inside a free viscous ball of liquid ends up moving with it
    // (towards the ball's centre, so with no angular momentum: the end state is a translation).
    Simulation sim(io::parse_scene(R"({"domain": {"min": [0,0,0], "max": [0.4,0.4,0.4], "resolution": 32},
        "gravity": [0,0,0], "solver": {"transfer": "apic"},
        "liquids": [{"shape": "sphere", "center": [0.2,0.2,0.2], "radius": 0.12, "viscosity": 20}],
        "obstacles": [{"shape": "sphere", "center": [0.15,0.2,0.2], "radius": 0.04,
                       "motion": {"type": "rigid", "density": 1000, "velocity": [0.04, 0, 0]}}],
        "output": {"fps": 20, "frames": 40}})", "viscous_momentum.json"));
    const double m = sim.particle_mass(), mb = sim.scene().obstacles[0].motion.rigid.mass.mass;
    auto liquid = [&] { return test::momentum(std::as_const(sim).particles(), m); };
    const Vec3d p0 = liquid() + sim.bodies()[0].state.v * mb;
    const double total_mass = mb + m * double(sim.particles().size());
    for (int f = 0; f <= 40; ++f) {
        if (f > 0) sim.advance_frame();
        const Vec3d pt = liquid() + sim.bodies()[0].state.v * mb;
        r.row({f / 20.0, f <= 10 ? speeds[0][size_t(f)] : NAN, f <= 10 ? speeds[1][size_t(f)] : NAN, length(pt),
               length(sim.bodies()[0].state.v), length(p0) / total_mass});
        if (f == 40) {
            r.check("viscous ball: |P(2 s) − P(0)| / |P(0)|", length(pt - p0) / length(p0), "0", "≤ 0.02", length(pt - p0) <= 0.02 * length(p0));
            const Vec3d common = p0 / total_mass, vb = sim.bodies()[0].state.v;
            r.check("viscous ball: body's velocity at 2 s against P(0)/(m_body + m_liquid)", length(vb - common) / length(common), "0",
                    "≤ 0.05", length(vb - common) <= 0.05 * length(common));
        }
    }
    r.notes.push_back("Sinking: a ball of 2 ρ_w, R = 2 cm (3.2 cells), in a 0.2 m tank (32³) of liquid at μ = 20 and 40 Pa·s (Re < 0.1). "
                      "The bodies are no-slip to the viscous solve. The speed over the unbounded Stokes speed falls with resolution "
                      "(1.17 at 28³, 1.03 at 40³, 0.90 at 56³), toward the wall-slowed value below 1. "
                      "Free ball: μ = 20 Pa·s, zero gravity, APIC; before the bodies took part in the viscous solve the total gained 36 % in 1 s. The liquid takes the body's motion over its viscous time ρR²/μ = 0.7 s.");
    return r;
}

// ---------------------------------------------------------------------------------------------
// Narrow-band FLIP (stages/narrow_band.h) against the full particle set: the Martin & Moyce
// column (n² = 2) with the band on and off (front and volume), the sloshing period with the band,
// and the dam break's 10 s volume with it.

Report narrow_band() {
    Report r("narrow_band", "Narrow-band FLIP against all particles: front, period and volume");
    const double a = 0.05715, gacc = 9.81;
    const int cells = 20;
    const double dx = a / cells, n = std::sqrt(2.0), t_end = 3.4 / (n * std::sqrt(gacc / a));
    r.columns = {"T", "Z_all", "Z_band", "volume_all", "volume_band", "particle_share"};
    std::vector<double> T, Z[2], V[2], share;
    for (const bool band : {false, true}) {
        char text[1024];
        std::snprintf(text, sizeof text, R"({"name": "column", "domain": {"min": [0, 0, 0], "max": [%.17g, %.17g, %.17g],
          "resolution": [%d, %d, 4]}, "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [%.17g, %.17g, 1]}],
          "solver": {"narrow_band": {"enabled": %s}}, "output": {"fps": %.17g}})", 5.5 * a, 2.4 * a, 4 * dx,
                      int(5.5 * cells), int(2.4 * cells), a, 2 * a, band ? "true" : "false", 40 / t_end);
        Simulation sim(io::parse_scene(text, "column.json"));
        const FrameStats f0 = sim.measure();
        const double all = 8.0 * cells * 2 * cells * 4;
        while (sim.time() < t_end) {
            const FrameStats f = sim.advance_frame();
            const Particles& p = sim.particles();
            double front = 0;
            for (size_t i = 0; i < p.size(); ++i) front = std::max(front, double(p.x[i]));
            if (!band) T.push_back(n * sim.time() * std::sqrt(gacc / a));
            Z[band].push_back(front / a);
            V[band].push_back(f.liquid_volume / f0.liquid_volume);
            if (band) share.push_back(double(f.particles) / all);
        }
    }
    double worst = 0, vworst = 0;
    for (size_t i = 0; i < T.size() && i < Z[1].size(); ++i) {
        worst = std::max(worst, std::abs(Z[1][i] / Z[0][i] - 1));
        vworst = std::max(vworst, std::abs(V[1][i] - 1));
        r.row({T[i], Z[0][i], Z[1][i], V[0][i], V[1][i], share[i]});
    }
    const double front_shifted = rms_against(kFront2, T, Z[1], 0.25);
    r.check("column n² = 2: front with the band against without, max |Z_band / Z_all - 1|", worst, "0", "≤ 0.02",
            worst <= 0.02);
    r.check("column n² = 2 with the band: front, RMS error in Z against Martin & Moyce, T shifted by 0.25", front_shifted,
            "0", "≤ 0.15", front_shifted <= 0.15);
    double vall = 0;
    for (double v : V[0]) vall = std::max(vall, std::abs(v - 1));
    r.check("column n² = 2 with the band: max |V / V0 - 1|", vworst, "0", "≤ 0.01", vworst <= 0.01);
    r.report("column n² = 2 without the band: max |V / V0 - 1|", vall, "0");
    r.report("column n² = 2 with the band: particles at the start, share of all", share.empty() ? NAN : share.front(), "–");
    // The sloshing tank (the sloshing case's, FLIP 0.95), with the band and without. Its measure
    // is the surface's height at the two walls from the tracked surface (the zero of φ up the
    // first and the last column of cells): the deep liquid has no particles to average.
    const double L = 1.0, h = 0.5, amp = 0.01, k = kPi / L;
    const double Tslosh = 2 * kPi / std::sqrt(gacc * k * std::tanh(k * h));
    auto slosh = [&](bool band, size_t& fewest) {
        const std::string text = R"({"name": "sloshing", "domain": {"min": [0, 0, 0], "max": [1, 0.75, 0.0625], "resolution": [64, 48, 4]},
          "solver": {"narrow_band": {"enabled": )" + std::string(band ? "true" : "false") + R"(}},
          "liquids": [{"shape": "plane", "point": [0.5, 0.5, 0], "normal": [)" + num(-2 * amp / L, "%.17g") + R"(, 1, 0]}],
          "output": {"fps": 60}})";
        Simulation sim(io::parse_scene(text, "sloshing.json"));
        auto height = [&](int i) {
            const Array3<float>& phi = sim.surface_phi();
            const GridSpec g = sim.grid();
            double sum = 0;
            for (int kk = 0; kk < g.n.z; ++kk)
                for (int j = 0; j + 1 < g.n.y; ++j) {
                    const double p0 = phi(i, j, kk), p1 = phi(i, j + 1, kk);
                    if (p0 < 0 && p1 >= 0) {
                        sum += g.cell_center(i, j, kk).y + g.dx * p0 / (p0 - p1);
                        break;
                    }
                }
            return sum / g.n.z;
        };
        std::vector<double> ts, xs;
        fewest = SIZE_MAX;
        auto sample = [&] {
            ts.push_back(sim.time());
            xs.push_back(height(0) - height(sim.grid().n.x - 1));
            fewest = std::min(fewest, sim.particles().size());
        };
        sample();
        while (sim.time() < 3.2 * Tslosh) {
            sim.advance_frame();
            sample();
        }
        return measure_sloshing(ts, xs);
    };
    size_t fewest = 0;
    r.report("sloshing without the band, FLIP 0.95: period", slosh(false, fewest).period, num(Tslosh) + " s", "s");
    const Sloshing m = slosh(true, fewest);
    r.check("sloshing with the band, FLIP 0.95: period", m.period, num(Tslosh) + " s", "within 1 %",
            std::abs(m.period / Tslosh - 1) <= 0.01 && m.crossings >= 5, "s");
    r.report("sloshing with the band: fewest particles, share of all", double(fewest) / (8.0 * 64 * 32 * 4), "–");
    // A dam break down a 6 m channel (a 0.6 m column, 32 cells a metre, a 4-cell slab), its
    // front over 1 s with the band and without: it never reaches the far wall.
    {
        std::vector<double> front[2];
        for (const bool band : {false, true}) {
            const std::string text = R"({"name": "channel", "domain": {"min": [0, 0, 0], "max": [6, 1, 0.125], "resolution": [192, 32, 4]},
              "solver": {"narrow_band": {"enabled": )" + std::string(band ? "true" : "false") + R"(}},
              "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.6, 0.6, 1]}], "output": {"fps": 20}})";
            Simulation sim(io::parse_scene(text, "channel.json"));
            while (sim.time() < 1.0 - 1e-9) {
                sim.advance_frame();
                const Particles& p = sim.particles();
                double x = 0;
                for (size_t i = 0; i < p.size(); ++i) x = std::max(x, double(p.x[i]));
                front[band].push_back(x);
            }
        }
        double worst_front = 0;
        for (size_t i = 0; i < front[0].size() && i < front[1].size(); ++i)
            worst_front = std::max(worst_front, std::abs(front[1][i] / front[0][i] - 1));
        r.check("dam break down a 6 m channel: front with the band against without over 1 s, max relative difference",
                worst_front, "0", "≤ 0.02", worst_front <= 0.02);
        r.report("dam break down a 6 m channel: front at 1 s without the band", front[0].empty() ? NAN : front[0].back(), "–", "m");
    }
    // The dam break over 10 s at 32³, the volume correction on (dam_break_volume's run).
    {
        Scene s = io::load_scene_file(scene_path("dam_break.json"));
        s.resolution = {32, 32, 32};
        s.solver.narrow_band = true;
        Simulation sim(s);
        const FrameStats f0 = sim.measure();
        double worst10 = 0;
        while (sim.time() < 10.0 - 1e-9) {
            const FrameStats f = sim.advance_frame();
            const double ratio = f.liquid_volume / f0.liquid_volume;
            worst10 = std::isfinite(ratio) ? std::max(worst10, std::abs(ratio - 1)) : INFINITY;
        }
        r.check("dam break 32³ with the band: max |V / V0 - 1| over 10 s", worst10, "0", "≤ 0.01", worst10 <= 0.01);
    }
    r.notes.push_back("band width 4 cells (the default); front: max x of the particles; the column's particle share is of "
                      "the 8 per cell the liquid holds without the band");
    return r;
}
}  // namespace

int main(int argc, char** argv) {
    const std::map<std::string, std::function<Report()>> cases = {
        {"hydrostatic", hydrostatic}, {"sloshing", sloshing}, {"rotating_sphere", rotating_sphere},
        {"poisson", poisson},         {"dam_break_volume", dam_break_volume}, {"column_collapse", column_collapse},
        {"source_flux", source_flux}, {"color_diffusion", color_diffusion}, {"viscous_sloshing", viscous_sloshing},
        {"taylor_green", taylor_green}, {"viscous_slump", viscous_slump}, {"laplace_pressure", laplace_pressure},
        {"rayleigh_oscillation", rayleigh_oscillation}, {"floating_bodies", floating_bodies}, {"body_momentum", body_momentum},
        {"friction_slope", friction_slope}, {"deforming_level", deforming_level},
        {"viscous_body", viscous_body}, {"narrow_band", narrow_band}};
    const std::vector<std::string> order = {"hydrostatic", "sloshing", "rotating_sphere", "poisson", "column_collapse",
                                            "dam_break_volume", "source_flux", "color_diffusion", "viscous_sloshing",
                                            "taylor_green", "viscous_slump", "laplace_pressure", "rayleigh_oscillation",
                                            "floating_bodies", "body_momentum", "friction_slope", "deforming_level",
                                            "viscous_body", "narrow_band"};
    fs::path out = "validation";
    std::vector<std::string> todo;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "--out" && i + 1 < argc) out = argv[++i];
        else if (a == "all") todo.insert(todo.end(), order.begin(), order.end());
        else if (cases.count(a)) todo.push_back(a);
        else {
            std::fprintf(stderr, "flipsim_validation: unknown case '%s' (cases: all", a.c_str());
            for (const auto& c : order) std::fprintf(stderr, ", %s", c.c_str());
            std::fprintf(stderr, ")\n");
            return 2;
        }
    }
    if (todo.empty()) {
        std::fprintf(stderr, "usage: flipsim_validation [--out DIR] CASE... | all\n");
        return 2;
    }
    std::error_code ec;
    fs::create_directories(out, ec);
    if (ec) {
        std::fprintf(stderr, "flipsim_validation: cannot create '%s': %s\n", out.c_str(), ec.message().c_str());
        return 2;
    }
    bool all = true;
    for (const std::string& c : todo) {
        std::printf("%s\n", c.c_str());
        const auto t0 = std::chrono::steady_clock::now();
        Report r = cases.at(c)();
        const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        r.notes.push_back("wall time " + num(secs, "%.1f") + " s");
        r.write(out);
        std::printf("  -> %s (%.1f s)\n", r.pass ? "PASS" : "FAIL", secs);
        all = all && r.pass;
    }
    return all ? 0 : 1;
}

// The Python module `flipsim` (pybind11, numpy): scenes, a Simulation to step frame by frame,
// and run(), the whole run as `flipsim run` does it (flipsim/run.h). Bad input raises ValueError
// with flipsim's message (the file, the key, what was expected); a guard that stops a frame
// raises RuntimeError. The solver runs without the GIL; on_frame takes it back.
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <optional>
#include <sstream>
#include <utility>

#include "flipsim/core/parallel.h"
#include "flipsim/flipsim.h"
#include "io/output.h"
#include "io/ply.h"
#include "io/process.h"
#include "runner/sweep.h"

namespace py = pybind11;
using namespace flipsim;

namespace {

/// {"solver.flip_ratio": 0.6, "liquids.0.velocity": [1, 0, 0]} as `--set` takes them: strings
/// as written (parsed as JSON where they parse, as on the command line), anything else as JSON.
std::vector<std::string> override_strings(const py::object& overrides) {
    std::vector<std::string> out;
    if (overrides.is_none()) return out;
    if (!py::isinstance<py::dict>(overrides)) throw py::type_error("overrides: expected a dict of {key: value}");
    const py::object dumps = py::module_::import("json").attr("dumps");
    for (const auto& [k, v] : overrides.cast<py::dict>()) {
        const std::string key = py::str(k);
        const std::string value = py::isinstance<py::str>(v) ? v.cast<std::string>() : dumps(v).cast<std::string>();
        out.push_back(key + "=" + value);
    }
    return out;
}

/// A frame's stats.csv row as {column: value}: the same names and the same numbers the file has.
py::dict stats_dict(const FrameStats& f) {
    io::StatsCsv csv;
    csv.add(f);
    std::istringstream lines(csv.text());
    std::string header, row;
    std::getline(lines, header);
    std::getline(lines, row);
    py::dict d;
    std::istringstream hs(header), rs(row);
    std::string name, value;
    while (std::getline(hs, name, ',') && std::getline(rs, value, ',')) {
        // Integers stay integers (frame, substeps, counts); the rest are floats.
        if (value.find_first_of(".eEn") == std::string::npos) d[py::str(name)] = py::int_(std::stoll(value));
        else d[py::str(name)] = py::float_(std::stod(value));
    }
    return d;
}

/// (N, 3) float32 from three channels.
py::array_t<float> columns(const std::vector<float>& a, const std::vector<float>& b, const std::vector<float>& c) {
    py::array_t<float> out({py::ssize_t(a.size()), py::ssize_t(3)});
    auto m = out.mutable_unchecked<2>();
    for (size_t i = 0; i < a.size(); ++i) {
        m(py::ssize_t(i), 0) = a[i];
        m(py::ssize_t(i), 1) = b[i];
        m(py::ssize_t(i), 2) = c[i];
    }
    return out;
}

using Float3 = py::array_t<float, py::array::c_style | py::array::forcecast>;

Vec3d vec3(const std::vector<double>& v, const char* what) {
    if (v.size() != 3) throw py::value_error(std::string(what) + ": expected 3 numbers");
    return {v[0], v[1], v[2]};
}

/// A Simulation with the thread limit it was made with (held for its lifetime).
struct PySimulation {
    std::unique_ptr<ThreadLimit> limit;
    std::unique_ptr<Simulation> sim;

    PySimulation(const Scene& scene, std::optional<int> threads) {
        if (threads && *threads < 1) throw py::value_error("threads: expected at least 1 (None: all cores)");
        if (threads) limit = std::make_unique<ThreadLimit>(*threads);
        sim = std::make_unique<Simulation>(scene);
    }

    py::dict advance_frame() {
        FrameStats f;
        {
            py::gil_scoped_release free;
            f = sim->advance_frame();
        }
        return stats_dict(f);
    }

    void set_particles(const Float3& positions, const Float3& velocities) {
        if (positions.ndim() != 2 || positions.shape(1) != 3)
            throw py::value_error("positions: expected an array of shape (N, 3)");
        if (velocities.ndim() != 2 || velocities.shape(1) != 3 || velocities.shape(0) != positions.shape(0))
            throw py::value_error("velocities: expected an array of shape (N, 3), N = " + std::to_string(positions.shape(0)) +
                                  " as positions");
        const auto p = positions.unchecked<2>();
        const auto v = velocities.unchecked<2>();
        Particles out;
        out.reserve(size_t(p.shape(0)));
        for (py::ssize_t i = 0; i < p.shape(0); ++i) {
            for (int c = 0; c < 3; ++c)
                if (!std::isfinite(p(i, c)) || !std::isfinite(v(i, c)))
                    throw py::value_error("particle " + std::to_string(i) + ": positions and velocities must be finite");
            out.push_back({p(i, 0), p(i, 1), p(i, 2)}, {v(i, 0), v(i, 1), v(i, 2)});
        }
        sim->set_particles(std::move(out));
    }

    /// The particle file `flipsim run` writes for the current frame, byte for byte.
    py::bytes particle_ply() const {
        const OutputSettings& o = sim->scene().output;
        char comment[96];
        std::snprintf(comment, sizeof comment, "flipsim frame %d time %.9g", sim->frame(), sim->time());
        return py::bytes(io::encode_particles_ply(std::as_const(*sim).particles(), comment, o.particle_affine, o.particle_attributes));
    }
};

/// flipsim.run: RunOptions from keywords; on_frame(frame, stats) with the GIL, its exception
/// (if any) raised once the run has stopped and checkpointed.
int py_run(const Scene& scene, const std::filesystem::path& out, std::optional<int> frames, std::optional<int> threads,
           const py::object& on_frame, bool resume, bool quiet) {
    RunOptions o;
    o.out = out;
    o.frames = frames.value_or(-1);
    if (threads && *threads < 1) throw py::value_error("threads: expected at least 1 (None: all cores)");
    o.threads = threads.value_or(0);
    o.resume = resume;
    o.quiet = quiet;
    o.handle_signals = true;  // Ctrl-C stops within a substep, checkpointed (exit 3), as for the CLI
    std::optional<py::error_already_set> raised;
    if (!on_frame.is_none()) {
        o.on_frame = [&](int frame, const FrameStats& f) {
            py::gil_scoped_acquire hold;
            try {
                const py::object r = on_frame(frame, stats_dict(f));
                return r.is_none() || r.cast<bool>();  // None (no return) goes on
            } catch (py::error_already_set& e) {
                raised = std::move(e);
                return false;
            }
        };
    }
    int code;
    {
        py::gil_scoped_release free;
        code = run(scene, o);
    }
    if (raised) throw std::move(*raised);
    return code;
}

}  // namespace

PYBIND11_MODULE(flipsim, m) {
    m.doc() = "flipsim: a FLIP/APIC liquid simulator (docs/python.md)";
    m.attr("__version__") = version();
    py::register_exception_translator([](std::exception_ptr p) {
        try {
            if (p) std::rethrow_exception(p);
        } catch (const InputError& e) {
            PyErr_SetString(PyExc_ValueError, e.what());
        } catch (const StopRequested& e) {
            PyErr_SetString(PyExc_RuntimeError, "the frame stopped: a stop was requested (request_stop)");
        }
    });

    py::class_<Scene>(m, "Scene", "A validated scene (docs/scene_format.md).")
        .def_static(
            "from_file",
            [](const std::filesystem::path& path, const py::object& overrides) { return load_scene(path, override_strings(overrides)); },
            py::arg("path"), py::arg("overrides") = py::none(),
            "Reads a scene file; overrides as `flipsim run --set` takes them: {\"solver.flip_ratio\": 0.6}.")
        .def_static(
            "from_json",
            [](const std::string& text, const py::object& overrides, const std::string& name) {
                return scene_from_json(text, name, override_strings(overrides));
            },
            py::arg("text"), py::arg("overrides") = py::none(), py::arg("name") = "scene.json",
            "A scene from JSON text (`name` stands for the file in messages; mesh paths are relative to the current folder).")
        .def_static(
            "default", [](const py::object& overrides) { return default_scene(override_strings(overrides)); },
            py::arg("overrides") = py::none(), "The built-in dam break.")
        .def("to_json", &scene_to_json, "The scene with every key (what a run writes to OUT/scene.json).")
        .def_property_readonly("name", [](const Scene& s) { return s.name; })
        .def_property_readonly("fps", [](const Scene& s) { return s.output.fps; })
        .def_property_readonly("frames", [](const Scene& s) { return s.output.frames; })
        .def_property_readonly("resolution", [](const Scene& s) { return std::vector<int>{s.resolution.x, s.resolution.y, s.resolution.z}; })
        .def("__repr__", [](const Scene& s) {
            return "<flipsim.Scene '" + s.name + "' " + std::to_string(s.resolution.x) + "x" + std::to_string(s.resolution.y) + "x" +
                   std::to_string(s.resolution.z) + ", " + std::to_string(s.output.frames) + " frames>";
        });

    py::class_<PySimulation>(m, "Simulation", "A simulation to step frame by frame.")
        .def(py::init<const Scene&, std::optional<int>>(), py::arg("scene"), py::arg("threads") = py::none())
        .def("advance_frame", &PySimulation::advance_frame, "Simulates one frame; returns its stats.csv row as a dict.")
        .def_property_readonly("time", [](const PySimulation& s) { return s.sim->time(); })
        .def_property_readonly("frame", [](const PySimulation& s) { return s.sim->frame(); })
        .def_property_readonly("particle_count", [](const PySimulation& s) { return s.sim->particles().size(); })
        .def_property_readonly(
            "positions", [](const PySimulation& s) { const Particles& p = std::as_const(*s.sim).particles(); return columns(p.x, p.y, p.z); },
            "(N, 3) float32, m, in the order the particle files list them (a copy).")
        .def_property_readonly(
            "velocities", [](const PySimulation& s) { const Particles& p = std::as_const(*s.sim).particles(); return columns(p.vx, p.vy, p.vz); },
            "(N, 3) float32, m/s (a copy).")
        .def("set_particles", &PySimulation::set_particles, py::arg("positions"), py::arg("velocities"),
             "Replaces the particles: (N, 3) arrays, finite, inside the domain.")
        .def(
            "set_obstacle_pose",
            [](PySimulation& s, size_t index, const std::vector<double>& translate, const std::vector<double>& rotate_deg) {
                s.sim->set_obstacle_pose(index, vec3(translate, "translate"), vec3(rotate_deg, "rotate_deg"));
            },
            py::arg("index"), py::arg("translate"), py::arg("rotate_deg") = std::vector<double>{0, 0, 0},
            "Moves obstacle `index` to this pose (relative to the scene's placement) over the next frame.")
        .def("request_stop", [](PySimulation& s) { s.sim->request_stop(); })
        .def("particle_ply", &PySimulation::particle_ply, "The particle file `flipsim run` writes for this frame, as bytes.")
        .def(
            "write_particles",
            [](const PySimulation& s, const std::filesystem::path& path) {
                const std::string bytes = s.particle_ply();
                std::ofstream f(path, std::ios::binary);
                f.write(bytes.data(), std::streamsize(bytes.size()));
                if (!f) throw py::value_error(path.string() + ": cannot write");
            },
            py::arg("path"));

    m.def(
        "sweep",
        [](const std::filesystem::path& scene, const py::dict& vary, const std::filesystem::path& out, std::optional<int> jobs,
           const py::object& overrides, bool run, bool force, std::string program, bool quiet) {
            if (vary.empty()) throw py::value_error("vary: expected {key: [values]} with at least one key");
            sweep::Definition d;
            d.scene = std::filesystem::absolute(scene).lexically_normal().string();
            const py::object dumps = py::module_::import("json").attr("dumps");
            for (const auto& [k, values] : vary) {
                sweep::Vary v;
                v.key = py::str(k);
                if (py::isinstance<py::str>(values) || !py::isinstance<py::sequence>(values))
                    throw py::value_error("vary['" + v.key + "']: expected a list of values");
                for (const py::handle x : values.cast<py::sequence>())
                    v.values.push_back(py::isinstance<py::str>(x) ? x.cast<std::string>() : dumps(x).cast<std::string>());
                if (v.values.empty()) throw py::value_error("vary['" + v.key + "']: expected at least one value, got an empty list");
                d.vary.push_back(v);
            }
            d.sets = override_strings(overrides);
            // The program each job runs: given, $FLIPSIM_BIN, `flipsim` on PATH.
            if (program.empty())
                if (const char* env = std::getenv("FLIPSIM_BIN"); env && *env) program = env;
            if (program.empty()) program = io::find_program("flipsim");
            if (program.empty()) throw py::value_error("flipsim: no flipsim program given, in $FLIPSIM_BIN or on PATH");
            d.flipsim = std::filesystem::absolute(program).lexically_normal().string();
            sweep::Sweep s = sweep::prepare(d, out.string(), force);
            if (run) {
                py::gil_scoped_release free;
                sweep::run(s, jobs.value_or(0), quiet);
            }
            py::list rows;
            for (const sweep::Run& r : s.runs) {
                py::dict row;
                row["run"] = r.name;
                for (size_t k = 0; k < d.vary.size(); ++k) row[py::str(d.vary[k].key)] = r.values[k];
                row["status"] = sweep::to_string(r.status);
                row["exit_code"] = r.exit_code;
                rows.append(row);
            }
            return rows;
        },
        py::arg("scene"), py::arg("vary"), py::arg("out"), py::arg("jobs") = py::none(), py::arg("overrides") = py::none(),
        py::arg("run") = true, py::arg("force") = false, py::arg("flipsim") = "", py::arg("quiet") = true,
        "A parameter sweep as `flipsim sweep` makes it: one run folder per combination of vary's values ({\"solver.seed\": [1, 2]}) "
        "under `out`, jobs.txt and manifest.csv; with run, the pending and interrupted runs on GNU parallel (`jobs` at once). "
        "Returns the manifest's rows as dicts (run, each key's value, status, exit_code).");

    m.def("run", &py_run, py::arg("scene"), py::arg("out"), py::arg("frames") = py::none(), py::arg("threads") = py::none(),
          py::arg("on_frame") = py::none(), py::arg("resume") = false, py::arg("quiet") = true,
          "Runs the scene into folder `out` exactly as `flipsim run` does; on_frame(frame, stats) returning False stops it "
          "with a checkpoint. Returns the exit code: 0 done, 1 a guard or a failed write stopped it, 3 stopped on request.");
}

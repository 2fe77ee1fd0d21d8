// Scene files: a round trip is the identity, and every class of bad input gets one message that
// names the file and the place.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>

#include <nlohmann/json.hpp>
#include <unistd.h>

#include "flipsim/core/error.h"
#include "flipsim/particles/seeding.h"
#include "io/scene_json.h"
#include "../test_util.h"

using namespace flipsim;

namespace {
std::string error_of(const std::string& text, const std::vector<io::Override>& ov = {}) {
    try {
        io::parse_scene(text, "scenes/bad.json", ov);
    } catch (const InputError& e) {
        return e.what();
    }
    return "(no error)";
}
const char* kGood = R"({
  "name": "dam_break",
  "domain":  {"min": [0,0,0], "max": [1,1,1], "resolution": [64,64,64]},
  "gravity": [0, -9.81, 0],
  "solver":  {"transfer": "flip", "flip_ratio": 0.95, "advection": "rk2",
              "cfl": 3.0, "max_substeps": 64, "particles_per_cell": 8, "seed": 1,
              "pressure": {"solver": "mic0pcg", "tolerance": 1e-6, "max_iterations": 2000}},
  "liquids": [{"shape": "box", "min": [0,0,0], "max": [0.4,0.8,1], "velocity": [0,0,0]},
              {"shape": "sphere", "center": [0.7,0.7,0.5], "radius": 0.1}],
  "output":  {"fps": 30, "frames": 60, "particles": true}
})";
}  // namespace

TEST(SceneJson, IssueExampleParses) {
    const Scene s = io::parse_scene(kGood, "x.json");
    EXPECT_EQ(s.name, "dam_break");
    EXPECT_EQ(s.resolution, (Index3{64, 64, 64}));
    EXPECT_EQ(s.liquids.size(), 2u);
    EXPECT_EQ(s.liquids[1].shape.kind, ShapeKind::Sphere);
    EXPECT_DOUBLE_EQ(s.solver.flip_ratio, 0.95);
    EXPECT_EQ(s.output.frames, 60);
}

TEST(SceneJson, ResolvedSceneRoundTripsExactly) {
    const Scene a = io::parse_scene(kGood, "x.json");
    const std::string text = io::scene_to_json(a);
    const Scene b = io::parse_scene(text, "scene.json");
    EXPECT_EQ(io::scene_to_json(b), text);
}

TEST(SceneJson, DxAndScalarResolutionGiveTheSameGrid) {
    const Scene a = io::parse_scene(R"({"domain": {"max": [2, 1, 1], "dx": 0.0625}})", "x.json");
    const Scene b = io::parse_scene(R"({"domain": {"max": [2, 1, 1], "resolution": 32}})", "x.json");
    EXPECT_EQ(a.resolution, (Index3{32, 16, 16}));
    EXPECT_EQ(b.resolution, (Index3{32, 16, 16}));
}

TEST(SceneJson, SyntaxErrorNamesLineAndColumn) {
    const std::string e = error_of("{\n  \"name\": \"x\",\n  \"gravity\": [0, -9.81 0]\n}");
    EXPECT_NE(e.find("scenes/bad.json:3:"), std::string::npos) << e;
    EXPECT_NE(e.find("syntax error"), std::string::npos) << e;
}

TEST(SceneJson, ANumberTooLargeForADoubleIsAnInputErrorWithItsPlace) {
    // Found by the scene fuzzer: nlohmann's out_of_range escaped as an internal error.
    const std::string e = error_of("{\n  \"domain\": {\"size\": [1, 2e999, 1]}}");
    EXPECT_NE(e.find("scenes/bad.json:2:26: number out of range: '2e999' does not fit a double"), std::string::npos) << e;
    try {
        io::parse_scene("{}", "s.json", {{"solver.cfl", "1e400"}});
        FAIL() << "accepted";
    } catch (const InputError& x) {
        EXPECT_NE(std::string(x.what()).find("--set:solver.cfl: expected a number within the range of a double, got '1e400'"),
                  std::string::npos) << x.what();
    }
}

TEST(SceneJson, UnknownKeyIsAnErrorWithASuggestion) {
    const std::string e = error_of(R"({"solver": {"flip_ration": 0.5}})");
    EXPECT_NE(e.find("scenes/bad.json:/solver/flip_ration"), std::string::npos) << e;
    EXPECT_NE(e.find("did you mean 'flip_ratio'"), std::string::npos) << e;
}

TEST(SceneJson, WrongTypeNamesThePathAndTheExpectedType) {
    const std::string e = error_of(R"({"solver": {"cfl": "fast"}})");
    EXPECT_NE(e.find("scenes/bad.json:/solver/cfl"), std::string::npos) << e;
    EXPECT_NE(e.find("expected a number"), std::string::npos) << e;
    const std::string e2 = error_of(R"({"liquids": [{"shape": "box", "min": [0,0], "max": [1,1,1]}]})");
    EXPECT_NE(e2.find("/liquids/0/min"), std::string::npos) << e2;
    EXPECT_NE(e2.find("array of 3 numbers"), std::string::npos) << e2;
}

TEST(SceneJson, OutOfRangeValueNamesTheRange) {
    const std::string e = error_of(R"({"solver": {"flip_ratio": 1.4}})");
    EXPECT_NE(e.find("scenes/bad.json:/solver/flip_ratio: expected a number in [0, 1], got 1.4"), std::string::npos) << e;
    const std::string e2 = error_of(R"({"domain": {"max": [1, 1, 1], "resolution": [32, 16, 32]}})");
    EXPECT_NE(e2.find("/domain/resolution/1"), std::string::npos) << e2;
    EXPECT_NE(e2.find("cubes"), std::string::npos) << e2;
    const std::string e3 = error_of(R"({"advection": "rk2"})");
    EXPECT_NE(e3.find("unknown key 'advection'"), std::string::npos) << e3;
    const std::string e4 = error_of(R"({"solver": {"advection": "rk5"}})");
    EXPECT_NE(e4.find("expected one of \"euler\", \"rk2\", \"rk3\", \"rk4\""), std::string::npos) << e4;
}

TEST(SceneJson, ViscosityKeysAreCheckedAndRoundTrip) {
    for (const char* where : {R"({"liquids": [{"shape": "sphere", "center": [0.5, 0.5, 0.5], "radius": 0.2, "viscosity": -1}]})",
                              R"({"sources": [{"shape": "sphere", "center": [0.5, 0.5, 0.5], "radius": 0.2, "viscosity": -0.5}]})"}) {
        const std::string e = error_of(where);
        EXPECT_NE(e.find("/viscosity: expected a number in [0, 10000000], got -"), std::string::npos) << e;
    }
    const std::string e = error_of(R"({"liquids": [{"shape": "sphere", "center": [0.5, 0.5, 0.5], "radius": 0.2, "viscosity": "honey"}]})");
    EXPECT_NE(e.find("/liquids/0/viscosity: expected a number"), std::string::npos) << e;
    const std::string e2 = error_of(R"({"solver": {"viscosity": {"tolerance": 0}}})");
    EXPECT_NE(e2.find("/solver/viscosity/tolerance"), std::string::npos) << e2;
    const Scene s = io::parse_scene(R"({"liquids": [{"shape": "sphere", "center": [0.5, 0.5, 0.5], "radius": 0.2, "viscosity": 3.5}],
      "domain": {"sides": {"x_min": {"type": "inflow", "velocity": [1, 0, 0], "viscosity": 2}}},
      "solver": {"viscosity": {"tolerance": 1e-5, "max_iterations": 300}}})", "v.json");
    EXPECT_EQ(s.liquids[0].viscosity, 3.5);
    EXPECT_EQ(s.sides.inflow[0][0].viscosity, 2.0);
    EXPECT_EQ(s.solver.viscosity_tolerance, 1e-5);
    EXPECT_EQ(s.solver.viscosity_max_iterations, 300);
    const Scene back = io::parse_scene(io::scene_to_json(s), "back.json");
    EXPECT_EQ(io::scene_to_json(back), io::scene_to_json(s));
    EXPECT_EQ(back.liquids[0].viscosity, 3.5);
}

TEST(SceneJson, MissingFileIsAnInputError) {
    try {
        io::load_scene_file("/nonexistent/scene.json");
        FAIL();
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("/nonexistent/scene.json"), std::string::npos);
        EXPECT_NE(std::string(e.what()).find("no such file"), std::string::npos);
    }
}

TEST(SceneJson, OverridesSetAnyKeyByDottedPath) {
    const Scene s = io::parse_scene(kGood, "x.json",
                                    {io::parse_override("solver.flip_ratio=0.6"),
                                     io::parse_override("domain.resolution=[96,96,96]"),
                                     io::parse_override("liquids.1.velocity=[1,2,3]"),
                                     io::parse_override("name=other")});
    EXPECT_DOUBLE_EQ(s.solver.flip_ratio, 0.6);
    EXPECT_EQ(s.resolution, (Index3{96, 96, 96}));
    EXPECT_EQ(s.liquids[1].velocity, Vec3d(1, 2, 3));
    EXPECT_EQ(s.name, "other");
    const std::string e = error_of(kGood, {io::parse_override("solver.flip_ratio=2")});
    EXPECT_NE(e.find("/solver/flip_ratio"), std::string::npos) << e;
    EXPECT_THROW(io::parse_override("novalue"), InputError);
}

namespace {
const char* kObstacles = R"({
  "domain": {"resolution": 16, "sides": {"x_max": "open", "y_max": "wall"}},
  "solver": {"cut_cells": false},
  "liquids": [{"shape": "cylinder", "center": [0.3, 0.3, 0.5], "radius": 0.1, "height": 0.2, "axis": "x"},
              {"shape": "plane", "point": [0, 0.1, 0], "normal": [0, 1, 0]}],
  "obstacles": [
    {"shape": "box", "min": [0.6, 0, 0], "max": [0.7, 0.5, 1], "rotate": [0, 0, 10]},
    {"shape": "sphere", "center": [0.5, 0.5, 0.5], "radius": 0.1,
     "motion": {"type": "constant", "velocity": [1, 0, 0], "angular_velocity": [0, 90, 0]}},
    {"shape": "cylinder", "center": [0.2, 0.5, 0.5], "radius": 0.05, "height": 0.5, "pivot": [0.2, 0.8, 0.5],
     "motion": {"type": "keyframes", "keys": [{"time": 0, "rotate": [0, 0, 0]},
                                              {"time": 1, "rotate": [0, 0, 30], "translate": [0.1, 0, 0]}]}}]
})";
}  // namespace

TEST(SceneJson, ObstaclesSidesAndShapesRoundTrip) {
    const Scene s = io::parse_scene(kObstacles, "obstacles.json");
    ASSERT_EQ(s.obstacles.size(), 3u);
    EXPECT_TRUE(s.sides.open[0][1]);
    EXPECT_FALSE(s.sides.open[1][1]);
    EXPECT_FALSE(s.solver.cut_cells);
    EXPECT_EQ(s.liquids[0].shape.kind, ShapeKind::Cylinder);
    EXPECT_EQ(s.liquids[0].shape.axis, 0);
    EXPECT_EQ(s.obstacles[1].motion.kind, MotionKind::Constant);
    EXPECT_EQ(s.obstacles[2].motion.keys.size(), 2u);
    EXPECT_EQ(s.obstacles[2].pivot, Vec3d(0.2, 0.8, 0.5));
    EXPECT_EQ(s.obstacles[1].pivot, Vec3d(0.5, 0.5, 0.5));  // the shape's centre by default
    const std::string once = io::scene_to_json(s);
    EXPECT_EQ(io::scene_to_json(io::parse_scene(once, "resolved.json")), once);
}

TEST(SceneJson, BadObstaclesNameTheirPlace) {
    EXPECT_NE(error_of(R"({"obstacles": [{"shape": "cone"}]})").find("/obstacles/0/shape: expected one of \"box\""), std::string::npos);
    EXPECT_NE(error_of(R"({"obstacles": [{"shape": "sphere", "center": [0,0,0]}]})").find("/obstacles/0/radius: missing required key"), std::string::npos);
    EXPECT_NE(error_of(R"({"obstacles": [{"shape": "mesh"}]})").find("/obstacles/0/path: missing required key 'path'"), std::string::npos);
    EXPECT_NE(error_of(R"({"obstacles": [{"shape": "plane", "point": [0,0,0], "normal": [0,0,0]}]})").find("/obstacles/0/normal: expected a non-zero"), std::string::npos);
    EXPECT_NE(error_of(R"({"obstacles": [{"shape": "sphere", "center": [0,0,0], "radius": 1, "motion": {"type": "keyframes", "keys": [{"time": 1}, {"time": 0.5}]}}]})")
                  .find("/obstacles/0/motion/keys/1/time: keyframe times must increase"), std::string::npos);
    EXPECT_NE(error_of(R"({"obstacles": [{"shape": "sphere", "center": [0,0,0], "radius": 1, "motion": {"type": "constant", "speed": 1}}]})")
                  .find("/obstacles/0/motion/speed: unknown key"), std::string::npos);
    EXPECT_NE(error_of(R"({"domain": {"sides": {"x_max": "gone"}}})").find("/domain/sides/x_max: expected one of \"wall\", \"open\""), std::string::npos);
    EXPECT_NE(error_of(R"({"domain": {"sides": {"xmax": "open"}}})").find("did you mean 'x_max'"), std::string::npos);
    EXPECT_NE(error_of(R"({"liquids": [{"shape": "mesh", "path": "nope.obj"}]})").find("nope.obj: cannot read mesh file: no such file"), std::string::npos);
}

TEST(SceneJson, DensityControlAndSurfaceKeys) {
    // Defaults follow particles_per_cell, also when it is set from the command line.
    const Scene d = io::default_scene({io::parse_override("solver.particles_per_cell=27")});
    EXPECT_EQ(d.solver.resolved_min_particles(), 13);
    EXPECT_EQ(d.solver.resolved_max_particles(), 54);
    EXPECT_EQ(d.solver.resolved_extrapolation_layers(), 5);
    const Scene c = io::default_scene({io::parse_override("solver.cfl=5")});
    EXPECT_EQ(c.solver.resolved_extrapolation_layers(), 7);
    const Scene s = io::parse_scene(R"({"solver": {"density_control": {"enabled": false, "max_particles_per_cell": 12},
                                       "level_set": {"surface_tolerance": 0.25}}})", "x.json");
    EXPECT_FALSE(s.solver.density_control);
    EXPECT_EQ(s.solver.resolved_min_particles(), 4);
    EXPECT_EQ(s.solver.resolved_max_particles(), 12);
    EXPECT_DOUBLE_EQ(s.solver.level_set.surface_tolerance, 0.25);
    // The resolved scene writes the numbers and reads back the same.
    const Scene back = io::parse_scene(io::scene_to_json(s), "back.json");
    EXPECT_EQ(back.solver.resolved_max_particles(), 12);
    EXPECT_FALSE(back.solver.density_control);
    EXPECT_DOUBLE_EQ(back.solver.level_set.surface_tolerance, 0.25);
    // Bad values name the key.
    std::string e = error_of(R"({"solver": {"density_control": {"min_particles_per_cell": 20}}})");
    EXPECT_NE(e.find("/solver/density_control/min_particles_per_cell: expected at most max_particles_per_cell (16), got 20"),
              std::string::npos) << e;
    e = error_of(R"({"solver": {"density_control": {"min_particle_per_cell": 2}}})");
    EXPECT_NE(e.find("did you mean 'min_particles_per_cell'"), std::string::npos) << e;
    e = error_of(R"({"solver": {"level_set": {"surface_tolerance": -1}}})");
    EXPECT_NE(e.find("/solver/level_set/surface_tolerance"), std::string::npos) << e;
}

TEST(SceneJson, TheResolvedSceneReadsBackToTheSameText) {
    // Found by the scene fuzzer: a plane's normal was normalized again on every read, so
    // scene.json read back was not the same scene (and a resume refused it).
    const std::string text = R"({"liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.5, 0.5, 0.5]}],
      "obstacles": [{"shape": "plane", "point": [0, 0.1, 0], "normal": [0, 1, 0.2]},
                    {"shape": "box", "min": [0.6, 0, 0.3], "max": [0.8, 0.3, 0.6], "rotate": [10, 20, 30]}],
      "solver": {"runaway": "clamp"}, "output": {"checkpoint_every": 0}})";
    const std::string once = io::scene_to_json(io::parse_scene(text, "s.json", {}));
    EXPECT_EQ(io::scene_to_json(io::parse_scene(once, "scene.json", {})), once);
}

TEST(SceneJson, ApicAndRotatingLiquidsParseSeedAndRoundTrip) {
    const std::string text = R"({"domain": {"resolution": 16}, "solver": {"transfer": "apic"},
      "liquids": [{"shape": "sphere", "center": [0.5, 0.5, 0.5], "radius": 0.2, "velocity": [0.1, 0, 0],
                   "angular_velocity": [0, 0, 2]},
                  {"shape": "box", "min": [0, 0, 0], "max": [1, 0.2, 1], "angular_velocity": [1, 0, 0],
                   "center": [0.5, 0, 0.5]}]})";
    const Scene s = io::parse_scene(text, "s.json");
    EXPECT_EQ(s.solver.transfer, TransferKind::Apic);
    EXPECT_EQ(s.solver.effective_flip_ratio(), 0.0);
    EXPECT_EQ(s.liquids[0].rotation_center(), Vec3d(0.5, 0.5, 0.5));  // the sphere's centre
    EXPECT_EQ(s.liquids[1].rotation_center(), Vec3d(0.5, 0, 0.5));    // the explicit one
    // velocity + ω × (p - centre): at (0.7, 0.5, 0.5) the sphere's liquid moves +y at 2·0.2.
    const Vec3d v = s.liquids[0].velocity_at({0.7, 0.5, 0.5});
    EXPECT_DOUBLE_EQ(v.x, 0.1);
    EXPECT_DOUBLE_EQ(v.y, 0.4);
    EXPECT_DOUBLE_EQ(v.z, 0.0);
    const std::string once = io::scene_to_json(s);
    EXPECT_NE(once.find("\"transfer\": \"apic\""), std::string::npos) << once;
    // A liquid without a rotation writes no angular_velocity: resolved scenes, and so the keys
    // of checkpoints written before the key existed, stay what they were.
    const std::string plain = io::scene_to_json(io::parse_scene(kGood, "x.json"));
    EXPECT_EQ(plain.find("angular_velocity"), std::string::npos) << plain;
    EXPECT_EQ(io::scene_to_json(io::parse_scene(once, "scene.json")), once);
    // Seeded particles carry the rotation, and APIC particles its gradient.
    SeedParams sp;
    sp.affine = true;
    const Particles p = seed_liquids({s.liquids[0]}, s.grid(), sp);
    ASSERT_GT(p.size(), 100u);
    ASSERT_TRUE(p.affine_enabled());
    for (size_t i = 0; i < p.size(); ++i) {
        const Vec3d want = s.liquids[0].velocity_at(p.position(i));
        ASSERT_NEAR(p.vx[i], want.x, 1e-6);
        ASSERT_NEAR(p.vy[i], want.y, 1e-6);
        ASSERT_EQ(p.affine[1][i], -2.0f);  // ∂u_x/∂y = -ω_z
        ASSERT_EQ(p.affine[3][i], 2.0f);   // ∂u_y/∂x = ω_z
        ASSERT_EQ(p.affine[0][i], 0.0f);
    }
    // Bad values name their place.
    const std::string e = error_of(R"({"liquids": [{"shape": "box", "min": [0,0,0], "max": [1,1,1], "angular_velocity": [0, 1]}]})");
    EXPECT_NE(e.find("/liquids/0/angular_velocity"), std::string::npos) << e;
    const std::string e2 = error_of(R"({"solver": {"transfer": "affine"}})");
    EXPECT_NE(e2.find("expected one of \"flip\", \"pic\", \"apic\""), std::string::npos) << e2;
}

// ---- docs/scene_format.md's defaults ------------------------------------------------------------
// Every table row of the scene format whose Default is a literal (a number, true/false, a quoted
// string, an array) is checked against the parser: the resolved scene of a scene without the key
// holds that value there, and giving the value explicitly resolves to the same scene (which also
// covers keys the resolved scene writes only when they differ from their default). Rows whose
// default is a phrase ("required", "0 (automatic)", "the shape's centre") are skipped.
namespace {
using nlohmann::json;

std::string trim(const std::string& s) {
    const size_t b = s.find_first_not_of(" \t"), e = s.find_last_not_of(" \t");
    return b == std::string::npos ? "" : s.substr(b, e - b + 1);
}

/// The cells of a Markdown table row ("\|" is a pipe inside a cell).
std::vector<std::string> table_cells(const std::string& line) {
    std::vector<std::string> cells;
    std::string cur;
    for (size_t i = 1; i < line.size(); ++i) {
        if (line[i] == '\\' && i + 1 < line.size() && line[i + 1] == '|') {
            cur += '|';
            ++i;
        } else if (line[i] == '|') {
            cells.push_back(trim(cur));
            cur.clear();
        } else {
            cur += line[i];
        }
    }
    return cells;
}

/// The `quoted` parts of a cell: "`a`, `b`" -> {"a", "b"}.
std::vector<std::string> code_spans(const std::string& cell) {
    std::vector<std::string> out;
    for (size_t b = cell.find('`'); b != std::string::npos; b = cell.find('`', b)) {
        const size_t e = cell.find('`', b + 1);
        if (e == std::string::npos) break;
        out.push_back(cell.substr(b + 1, e - b - 1));
        b = e + 1;
    }
    return out;
}

/// The documented default as JSON when the whole cell is one literal (in backticks or not).
std::optional<json> literal_default(std::string cell) {
    if (cell.size() >= 2 && cell.front() == '`' && cell.find('`', 1) == cell.size() - 1) cell = cell.substr(1, cell.size() - 2);
    if (cell.empty()) return std::nullopt;
    try {
        return json::parse(cell);
    } catch (const json::parse_error&) {
        return std::nullopt;  // a phrase
    }
}

struct DocRow {
    int line = 0;
    std::string section;  ///< the heading above the table
    std::string shape;    ///< the Shapes table: its "Shape" column, else empty
    std::string path;     ///< as documented: solver.pressure.tolerance, liquids[i].velocity, rotate
    json value;           ///< the documented default
};

/// The rows with a literal default of the tables headed `| Path | Type | Default |` (and the
/// Shapes table, `| Shape | Key | Type | Default |`); `skipped` counts the others.
std::vector<DocRow> documented_defaults(const std::string& file, int& skipped) {
    std::ifstream in(file);
    EXPECT_TRUE(in) << "cannot read " << file;
    std::vector<DocRow> rows;
    std::string line, section;
    int n = 0, path_col = -1, default_col = -1, shape_col = -1;
    while (std::getline(in, line)) {
        ++n;
        if (line.rfind("#", 0) == 0) section = trim(line.substr(line.find_first_not_of('#')));
        if (line.rfind("|", 0) != 0) {
            path_col = default_col = -1;  // the table ended
            continue;
        }
        const std::vector<std::string> cells = table_cells(line);
        if (path_col < 0) {  // a header?
            for (size_t c = 0; c < cells.size(); ++c) {
                if (cells[c] == "Path" || cells[c] == "Key") path_col = int(c);
                if (cells[c] == "Default") default_col = int(c);
                if (cells[c] == "Shape") shape_col = int(c);
            }
            if (default_col < 0) path_col = -1;
            if (path_col < 0 || cells[size_t(path_col)] == "Path") shape_col = -1;
            continue;
        }
        if (cells.size() <= size_t(std::max(path_col, default_col)) || cells[0].rfind("---", 0) == 0) continue;
        const std::optional<json> value = literal_default(cells[size_t(default_col)]);
        if (!value) {
            ++skipped;
            continue;
        }
        const std::vector<std::string> paths = code_spans(cells[size_t(path_col)]);
        EXPECT_FALSE(paths.empty()) << file << ":" << n << ": no `path` in the row";
        for (const std::string& p : paths) {
            DocRow r;
            r.line = n;
            r.section = section;
            r.shape = shape_col >= 0 ? trim(code_spans(cells[size_t(shape_col)]).at(0)) : "";
            r.path = p;
            r.value = *value;
            rows.push_back(r);
        }
    }
    return rows;
}

json resolved(const json& scene) { return json::parse(io::scene_to_json(io::parse_scene(scene.dump(), "empty.json"))); }

/// Equal, numbers within a relative 1e-9.
bool near(const json& a, const json& b) {
    if (a.is_number() && b.is_number()) {
        const double x = a.get<double>(), y = b.get<double>();
        return std::abs(x - y) <= 1e-9 * std::max(std::abs(x), std::abs(y));
    }
    if (a.is_array() && b.is_array()) {
        if (a.size() != b.size()) return false;
        for (size_t i = 0; i < a.size(); ++i)
            if (!near(a[i], b[i])) return false;
        return true;
    }
    if (a.is_object() && b.is_object()) {
        if (a.size() != b.size()) return false;
        for (auto it = a.begin(); it != a.end(); ++it)
            if (!b.contains(it.key()) || !near(*it, b[it.key()])) return false;
        return true;
    }
    return a == b;
}

/// Where a and b first differ (beyond near()): "/pointer: a against b"; empty if nowhere.
std::string first_difference(const json& a, const json& b, const std::string& at = "") {
    if (a.is_object() && b.is_object()) {
        for (auto it = a.begin(); it != a.end(); ++it) {
            if (!b.contains(it.key())) return at + "/" + it.key() + ": " + it->dump() + " against nothing";
            const std::string d = first_difference(*it, b[it.key()], at + "/" + it.key());
            if (!d.empty()) return d;
        }
        for (auto it = b.begin(); it != b.end(); ++it)
            if (!a.contains(it.key())) return at + "/" + it.key() + ": nothing against " + it->dump();
        return "";
    }
    if (a.is_array() && b.is_array() && a.size() == b.size()) {
        for (size_t i = 0; i < a.size(); ++i) {
            const std::string d = first_difference(a[i], b[i], at + "/" + std::to_string(i));
            if (!d.empty()) return d;
        }
        return "";
    }
    return near(a, b) ? "" : (at.empty() ? "/" : at) + ": " + a.dump() + " against " + b.dump();
}

/// The scene a row is checked in: `{}`, or the least scene with the array element, inflow side,
/// motion or shape the row is about. `at` is the row's place in it as a JSON pointer.
json scene_for(const DocRow& r, std::string& at, const std::string& mesh_file) {
    const json box = {{"shape", "box"}, {"min", {0.25, 0.25, 0.25}}, {"max", {0.75, 0.75, 0.75}}};
    std::string p = r.path;
    for (size_t i; (i = p.find("[i]")) != std::string::npos;) p.replace(i, 3, ".0");
    for (size_t i; (i = p.find("<side>")) != std::string::npos;) p.replace(i, 6, "x_min");
    if (!r.shape.empty()) p = "liquids.0." + p;  // the Shapes table: a liquid of that shape
    at = "/" + p;
    for (char& c : at) c = c == '.' ? '/' : c;
    const std::string head = p.substr(0, p.find('.'));
    json s = json::object();
    if (!r.shape.empty()) {
        json shape = {{"shape", json::parse(r.shape)}};
        const std::string kind = shape["shape"];
        if (kind == "box") shape.update(box);
        if (kind == "sphere" || kind == "ellipsoid" || kind == "cylinder") shape["center"] = {0.5, 0.5, 0.5};
        if (kind == "sphere" || kind == "cylinder") shape["radius"] = 0.2;
        if (kind == "cylinder") shape["height"] = 0.4;
        if (kind == "ellipsoid") shape["radii"] = {0.1, 0.2, 0.3};
        if (kind == "plane") shape.update({{"point", {0, 0.2, 0}}, {"normal", {0, 1, 0}}});
        if (kind == "mesh") shape["path"] = mesh_file;
        s["liquids"] = json::array({shape});  // (not {shape}: clang and gcc read a one-element brace list differently)
    } else if (head == "liquids" || head == "sources" || head == "sinks" || head == "obstacles") {
        s[head] = json::array({box});
        if (p.rfind("obstacles.0.motion.", 0) == 0 && p != "obstacles.0.motion.type")
            s[head][0]["motion"] = r.section == "Rigid bodies" ? json{{"type", "rigid"}, {"density", 500}} : json{{"type", "constant"}};
    } else if (head == "forces") {
        s[head] = json::array({p == "forces.0.wind" || p == "forces.0.rate"
                                   ? json{{"type", "drag"}, {"rate", 1}}
                                   : json{{"type", "vortex"}, {"center", {0.5, 0.5, 0.5}}, {"strength", 1}}});
    } else if (p.rfind("domain.sides.x_min.", 0) == 0) {
        s["domain"]["sides"]["x_min"] = {{"type", "inflow"}, {"velocity", {1, 0, 0}}};
    }
    return s;
}
}  // namespace

TEST(SceneJson, EmptySceneHasTheDocumentedDefaults) {
    const std::string doc = std::string(FLIPSIM_SOURCE_DIR) + "/docs/scene_format.md";
    const std::filesystem::path mesh = std::filesystem::temp_directory_path() / ("flipsim_doc_defaults_" + std::to_string(getpid()) + ".obj");
    {
        std::ofstream m(mesh);  // a cube of 0.5 m about the origin (the Shapes table's "mesh" rows)
        m << "v -.25 -.25 -.25\nv .25 -.25 -.25\nv .25 .25 -.25\nv -.25 .25 -.25\n"
             "v -.25 -.25 .25\nv .25 -.25 .25\nv .25 .25 .25\nv -.25 .25 .25\n"
             "f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 4 8 7 3\nf 1 5 8 4\nf 2 3 7 6\n";
    }
    int skipped = 0;
    const std::vector<DocRow> rows = documented_defaults(doc, skipped);
    int checked = 0, by_value = 0;
    for (const DocRow& r : rows) {
        std::string at;
        const json scene = scene_for(r, at, mesh.string());
        const std::string where = "docs/scene_format.md:" + std::to_string(r.line) + ": `" + r.path + "`" +
                                  (r.shape.empty() ? "" : " of a " + r.shape) + " documented default " + r.value.dump();
        if (at.find("/0/") != std::string::npos && !scene.contains(json::json_pointer(at.substr(0, at.find("/0/") + 2)))) {
            ADD_FAILURE() << where << ": the test has no scene for this array (add it to scene_for)";
            continue;
        }
        json base, given;
        try {
            base = resolved(scene);
        } catch (const InputError& e) {
            ADD_FAILURE() << where << ": the test's scene " << scene.dump() << " is invalid: " << e.what();
            continue;
        }
        // The resolved scene holds the default where it writes the key (in the documented form).
        const json::json_pointer ptr(at);
        if (base.contains(ptr) && (base[ptr].type() == r.value.type() || (base[ptr].is_number() && r.value.is_number()))) {
            EXPECT_TRUE(near(base[ptr], r.value)) << where << ", but a scene without it parses to " << base[ptr].dump();
            ++by_value;
        }
        // Giving the default explicitly changes nothing.
        json with = scene;
        with[ptr] = r.value;
        try {
            given = resolved(with);
            EXPECT_TRUE(near(given, base)) << where << ": giving it explicitly resolves to another scene than leaving it out, "
                                           << first_difference(given, base);
        } catch (const InputError& e) {
            ADD_FAILURE() << where << ": giving it explicitly is an error: " << e.what();
        }
        ++checked;
    }
    std::filesystem::remove(mesh);
    std::printf("docs/scene_format.md: checked %d documented defaults (%d read back from the resolved scene of a scene "
                "without the key), skipped %d rows whose default is a phrase\n", checked, by_value, skipped);
    EXPECT_GE(checked, 70) << "fewer literal defaults in docs/scene_format.md than expected: did its tables change form?";
}

#include "io/scene_json.h"

#include "flipsim/stages/surface_tension.h"

#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "flipsim/core/error.h"
#include "flipsim/geometry/mesh_sdf.h"
#include "io/input_file.h"
#include "io/mesh_io.h"

namespace flipsim::io {

using nlohmann::json;

namespace {

std::string fmt_num(double v) {
    std::ostringstream o;
    o.precision(12);
    o << v;
    return o.str();
}

std::string describe(const json& v) {
    std::string d = v.dump(-1, ' ', false, json::error_handler_t::replace);
    if (d.size() > 60) d = d.substr(0, 57) + "...";
    const char* t = v.is_string() ? "a string" : v.is_boolean() ? "a boolean" : v.is_number() ? "a number"
                  : v.is_array() ? "an array" : v.is_object() ? "an object" : "null";
    return std::string(t) + " " + d;
}

size_t edit_distance(const std::string& a, const std::string& b) {
    std::vector<size_t> prev(b.size() + 1), cur(b.size() + 1);
    for (size_t j = 0; j <= b.size(); ++j) prev[j] = j;
    for (size_t i = 1; i <= a.size(); ++i) {
        cur[0] = i;
        for (size_t j = 1; j <= b.size(); ++j)
            cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (a[i - 1] != b[j - 1])});
        std::swap(prev, cur);
    }
    return prev[b.size()];
}

/// Reads one JSON object, remembering which keys were consumed so leftovers are reported.
class Obj {
  public:
    Obj(const json& j, std::string ptr, const std::string& file) : j_(j), ptr_(std::move(ptr)), file_(file) {
        if (!j_.is_object()) fail(ptr_, "expected an object, got " + describe(j_));
    }
    [[noreturn]] void fail(const std::string& ptr, const std::string& what) const {
        throw InputError(file_, ptr.empty() ? "/" : ptr, what);
    }
    std::string at(const std::string& key) const { return ptr_ + "/" + key; }
    const json* find(const std::string& key) {
        known_.insert(key);
        auto it = j_.find(key);
        if (it == j_.end() || it->is_null()) return nullptr;
        return &*it;
    }
    bool has(const std::string& key) { return find(key) != nullptr; }

    double number(const std::string& key, double def, double lo, double hi, bool lo_open = false) {
        const json* v = find(key);
        if (!v) return def;
        return number_value(*v, at(key), lo, hi, lo_open);
    }
    double number_value(const json& v, const std::string& p, double lo, double hi, bool lo_open) const {
        const std::string range = std::string(lo_open ? "(" : "[") + fmt_num(lo) + ", " + fmt_num(hi) + "]";
        if (!v.is_number()) fail(p, "expected a number in " + range + ", got " + describe(v));
        const double x = v.get<double>();
        if (!std::isfinite(x) || x < lo || x > hi || (lo_open && x <= lo))
            fail(p, "expected a number in " + range + ", got " + fmt_num(x));
        return x;
    }
    long long integer(const std::string& key, long long def, long long lo, long long hi) {
        const json* v = find(key);
        if (!v) return def;
        return integer_value(*v, at(key), lo, hi);
    }
    long long integer_value(const json& v, const std::string& p, long long lo, long long hi) const {
        const std::string range = "[" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
        if (!v.is_number_integer()) {
            if (v.is_number_float() && std::floor(v.get<double>()) == v.get<double>() &&
                std::abs(v.get<double>()) < 9e15) {
                // 64.0 is accepted as 64
            } else {
                fail(p, "expected an integer in " + range + ", got " + describe(v));
            }
        }
        const long long x = v.is_number_integer() ? v.get<long long>() : (long long)v.get<double>();
        if (x < lo || x > hi) fail(p, "expected an integer in " + range + ", got " + std::to_string(x));
        return x;
    }
    bool boolean(const std::string& key, bool def) {
        const json* v = find(key);
        if (!v) return def;
        if (!v->is_boolean()) fail(at(key), "expected true or false, got " + describe(*v));
        return v->get<bool>();
    }
    std::string string(const std::string& key, const std::string& def) {
        const json* v = find(key);
        if (!v) return def;
        if (!v->is_string()) fail(at(key), "expected a string, got " + describe(*v));
        return v->get<std::string>();
    }
    std::string choice(const std::string& key, const std::string& def, const std::vector<std::string>& options) {
        const json* v = find(key);
        std::string list;
        for (const auto& o : options) list += (list.empty() ? "" : ", ") + ("\"" + o + "\"");
        if (!v) return def;
        if (!v->is_string()) fail(at(key), "expected one of " + list + ", got " + describe(*v));
        const std::string s = v->get<std::string>();
        for (const auto& o : options)
            if (o == s) return s;
        fail(at(key), "expected one of " + list + ", got \"" + s + "\"");
    }
    Vec3d vec3(const std::string& key, Vec3d def, double lo = -1e9, double hi = 1e9) {
        const json* v = find(key);
        if (!v) return def;
        if (!v->is_array() || v->size() != 3)
            fail(at(key), "expected an array of 3 numbers, got " + describe(*v));
        Vec3d r;
        for (int a = 0; a < 3; ++a) r[a] = number_value((*v)[size_t(a)], at(key) + "/" + std::to_string(a), lo, hi, false);
        return r;
    }
    Vec3d required_vec3(const std::string& key) {
        if (!has(key)) fail(at(key), "missing required key '" + key + "' (an array of 3 numbers)");
        return vec3(key, {});
    }
    Obj child(const std::string& key) {
        static const json empty = json::object();
        const json* v = find(key);
        return Obj(v ? *v : empty, at(key), file_);
    }
    /// Any key not consumed is a mistake in the scene: report it with the closest known key.
    void finish() const {
        for (auto it = j_.begin(); it != j_.end(); ++it) {
            if (known_.count(it.key())) continue;
            std::string best;
            size_t bd = 1000;
            for (const auto& k : known_) {
                const size_t d = edit_distance(it.key(), k);
                if (d < bd) { bd = d; best = k; }
            }
            std::string msg = "unknown key '" + it.key() + "'";
            if (!best.empty() && bd <= std::max<size_t>(2, best.size() / 3)) msg += " (did you mean '" + best + "'?)";
            else {
                std::string list;
                for (const auto& k : known_) list += (list.empty() ? "" : ", ") + k;
                msg += "; expected one of: " + list;
            }
            fail(at(it.key()), msg);
        }
    }
    const json& raw() const { return j_; }
    const std::string& ptr() const { return ptr_; }
    const std::string& file() const { return file_; }

  private:
    const json& j_;
    std::string ptr_;
    const std::string& file_;
    std::set<std::string> known_;
};

std::string line_col(const std::string& text, size_t byte) {
    size_t line = 1, col = 1;
    for (size_t i = 0; i < text.size() && i + 1 < byte; ++i) {
        if (text[i] == '\n') { ++line; col = 1; } else ++col;
    }
    return std::to_string(line) + ":" + std::to_string(col);
}

void apply_override(json& root, const Override& o, const std::string& file) {
    json value;
    try {
        value = json::parse(o.value);
    } catch (const json::parse_error&) {
        value = o.value;  // not JSON: a plain string
    } catch (const json::out_of_range&) {  // a number too large for a double
        throw InputError("--set", o.path, "expected a number within the range of a double, got '" + o.value + "'");
    }
    json* node = &root;
    std::string ptr;
    std::stringstream ss(o.path);
    std::string part;
    std::vector<std::string> parts;
    while (std::getline(ss, part, '.')) parts.push_back(part);
    for (size_t i = 0; i < parts.size(); ++i) {
        const std::string& key = parts[i];
        if (key.empty()) throw InputError("--set", o.path, "empty path component in '" + o.path + "'");
        ptr += "/" + key;
        const bool last = i + 1 == parts.size();
        if (node->is_array()) {
            char* end = nullptr;
            const long idx = std::strtol(key.c_str(), &end, 10);
            if (*end != 0 || idx < 0 || size_t(idx) >= node->size())
                throw InputError(file, ptr, "--set " + o.path + ": no array element '" + key + "' (array has " +
                                 std::to_string(node->size()) + " elements)");
            node = &(*node)[size_t(idx)];
        } else {
            if (node->is_null()) *node = json::object();
            if (!node->is_object())
                throw InputError(file, ptr, "--set " + o.path + ": '" + key + "' is inside a value that is not an object");
            node = &(*node)[key];
        }
        if (last) *node = value;
    }
}


/// The pattern's path for frame k ({frame} or {frame:0Nd} replaced); empty when malformed.
std::string frame_path(const std::string& pattern, int k) {
    std::string out;
    size_t at = 0;
    while (true) {
        const size_t b = pattern.find("{frame", at);
        if (b == std::string::npos) break;
        out += pattern.substr(at, b - at);
        size_t e = b + 6;
        int width = 0;
        if (e < pattern.size() && pattern[e] == ':') {
            if (e + 4 > pattern.size() || pattern[e + 1] != '0' || !std::isdigit((unsigned char)pattern[e + 2]) || pattern[e + 3] != 'd') return "";
            width = pattern[e + 2] - '0';
            e += 4;
        }
        if (e >= pattern.size() || pattern[e] != '}') return "";
        std::string num = std::to_string(k);
        if (int(num.size()) < width) num = std::string(size_t(width) - num.size(), '0') + num;
        out += num;
        at = e + 1;
    }
    return out + pattern.substr(at);
}

/// Reads every frame of a deforming mesh obstacle (frames 0 to `frames`), placed as its frame 0,
/// and their distance grids. A missing frame or another topology is an InputError naming the file.
std::shared_ptr<const MeshSequence> read_mesh_sequence(const MeshPlacement& where, int frames, double fps, double dx) {
    auto seq = std::make_shared<MeshSequence>();
    seq->fps = fps;
    const double inf = std::numeric_limits<double>::infinity();
    seq->lo = {inf, inf, inf};
    seq->hi = {-inf, -inf, -inf};
    const std::string first = frame_path(where.path, 0);
    for (int k = 0; k <= frames; ++k) {
        const std::string path = frame_path(where.path, k);
        std::error_code ec;
        if (!std::filesystem::exists(path, ec))
            throw InputError(path, "", "missing: frame " + std::to_string(k) + " of the deforming obstacle " + where.path +
                                           " (one mesh per output frame, 0 to " + std::to_string(frames) + ")");
        TriangleMesh m = read_mesh(path);
        if (k == 0) seq->triangles = m.triangles;
        else if (m.vertices.size() != seq->vertices[0].size() || m.triangles != seq->triangles)
            throw InputError(path, "", "has " + std::to_string(m.vertices.size()) + " vertices and " + std::to_string(m.triangles.size()) +
                                           " triangles, frame 0 (" + first + ") " + std::to_string(seq->vertices[0].size()) + " and " +
                                           std::to_string(seq->triangles.size()) + ": every frame of a deforming mesh has its topology");
        transform_mesh(m, where.scale, rotation_xyz_degrees(where.rotate_degrees), where.translate);
        Vec3d lo, hi;
        mesh_bounds(m, lo, hi);
        for (int a = 0; a < 3; ++a) { seq->lo[a] = std::min(seq->lo[a], lo[a]); seq->hi[a] = std::max(seq->hi[a], hi[a]); }
        if (k > 0)
            for (size_t i = 0; i < m.vertices.size(); ++i)
                seq->max_speed = std::max(seq->max_speed, length(m.vertices[i] - seq->vertices.back()[i]) * fps);
        seq->sdf.push_back(std::make_shared<SdfGrid>(mesh_sdf(m, dx)));
        seq->vertices.push_back(std::move(m.vertices));
    }
    return seq;
}

// The section parsers below fill default-constructed structs, and a key's default is the value
// its field holds before the key is read: the member initializer (sim/scene.h and the headers
// of its parts). So each default is written once, there; `flipsim validate` of `{}` prints them
// and tests/io/scene_json_test.cpp checks them against docs/scene_format.md.

std::string name_of(TransferKind k) { return std::string(to_string(k)); }
std::string name_of(AdvectionScheme a) { return std::string(to_string(a)); }
std::string name_of(RunawayPolicy p) { return std::string(to_string(p)); }
std::string name_of(PressureSolverKind k) { return std::string(to_string(k)); }
std::string name_of(MeshFormat f) { return std::string(to_string(f)); }
std::string name_of(ParticleFormat f) { return std::string(to_string(f)); }

/// A mesh shape's keys: the file (relative to `base_dir`; an obstacle's may be a frame
/// pattern, whose frame 0 is read here), its placement, and its SDF at spacing dx.
Shape parse_mesh_shape(Obj& o, double dx, const std::string& base_dir, std::vector<std::string>& warnings) {
    if (!o.has("path")) o.fail(o.at("path"), "missing required key 'path' (a mesh file: .obj, .ply or .stl)");
    const std::string rel = o.string("path", "");
    if (rel.empty()) o.fail(o.at("path"), "expected a mesh file path, got an empty string");
    MeshPlacement where;
    where.path = std::filesystem::absolute(std::filesystem::path(base_dir) / rel).lexically_normal().string();
    if (const json* sc = o.find("scale")) {
        if (sc->is_number()) {
            const double k = o.number_value(*sc, o.at("scale"), -1e9, 1e9, false);
            where.scale = {k, k, k};
        } else {
            where.scale = o.vec3("scale", where.scale);
        }
        for (int a = 0; a < 3; ++a)
            if (where.scale[a] == 0) o.fail(o.at("scale"), "expected a non-zero scale, got 0");
    }
    where.rotate_degrees = o.vec3("rotate", where.rotate_degrees, -36000, 36000);
    where.translate = o.vec3("translate", where.translate);
    // A frame pattern (a deforming obstacle): its frame 0 here, the others once the frame
    // count is known (read_deforming_obstacles).
    const bool pattern = where.path.find("{frame") != std::string::npos;
    std::string first = where.path;
    if (pattern) {
        first = frame_path(where.path, 0);
        if (first.empty())
            o.fail(o.at("path"), "expected a frame pattern {frame} or {frame:0Nd} (N a digit), as in \"blob_{frame:04d}.obj\"");
    }
    TriangleMesh mesh = read_mesh(first);
    for (auto& w : mesh_warnings(first, inspect_mesh(mesh))) warnings.push_back(w);
    transform_mesh(mesh, where.scale, rotation_xyz_degrees(where.rotate_degrees), where.translate);
    Vec3d lo, hi;
    mesh_bounds(mesh, lo, hi);
    // The SDF grid covers the placed mesh at the scene's cell size: refuse sizes that
    // would exhaust memory rather than fail hours in (2^28 nodes is 1 GiB of floats).
    double nodes = 1;
    for (int a = 0; a < 3; ++a) nodes *= (hi[a] - lo[a]) / dx + 7;
    if (!(nodes <= double(1 << 28)))
        o.fail(o.at("scale"), "the placed mesh spans " + fmt_num((hi.x - lo.x) / dx) + " x " + fmt_num((hi.y - lo.y) / dx) +
                                  " x " + fmt_num((hi.z - lo.z) / dx) + " cells; its distance field would need more than 2^28 samples (check 'scale')");
    Shape sh = Shape::from_mesh(std::make_shared<SdfGrid>(mesh_sdf(mesh, dx)), where);
    sh.center = (lo + hi) * 0.5;
    return sh;
}

/// Reads a shape object's geometry keys (not "velocity"/"motion"): box, sphere, cylinder, plane
/// or mesh. Mesh files are read relative to `base_dir` and turned into an SDF at spacing dx.
Shape parse_shape(Obj& o, double dx, const std::string& base_dir, std::vector<std::string>& warnings) {
    static const std::vector<std::string> kinds = {"box", "sphere", "ellipsoid", "cylinder", "plane", "mesh"};
    if (!o.has("shape"))
        o.fail(o.at("shape"), "missing required key 'shape' (\"box\", \"sphere\", \"ellipsoid\", \"cylinder\", \"plane\" or \"mesh\")");
    const std::string kind = o.choice("shape", "box", kinds);
    auto positive = [&](const char* key) {
        if (!o.has(key)) o.fail(o.at(key), std::string("missing required key '") + key + "' (a number > 0)");
        return o.number(key, 0, 0, 1e6, true);
    };
    const Shape fresh;  // the defaults of the optional keys (rotate, axis)
    Shape sh;
    if (kind == "box") {
        const Vec3d lo = o.required_vec3("min"), hi = o.required_vec3("max");
        for (int a = 0; a < 3; ++a)
            if (!(hi[a] > lo[a]))
                o.fail(o.at("max") + "/" + std::to_string(a), "expected max > min, got " + fmt_num(hi[a]) + " <= " + fmt_num(lo[a]));
        sh = Shape::box(lo, hi);
        sh.set_rotation(o.vec3("rotate", fresh.rotate_degrees, -36000, 36000));
    } else if (kind == "sphere") {
        const Vec3d c = o.required_vec3("center");
        sh = Shape::sphere(c, positive("radius"));
    } else if (kind == "ellipsoid") {
        const Vec3d c = o.required_vec3("center");
        const Vec3d r = o.required_vec3("radii");
        for (int a = 0; a < 3; ++a)
            if (!(r[a] > 0 && r[a] <= 1e6)) o.fail(o.at("radii") + "/" + std::to_string(a), "expected a number in (0, 1e6], got " + fmt_num(r[a]));
        sh = Shape::ellipsoid(c, r);
        sh.set_rotation(o.vec3("rotate", fresh.rotate_degrees, -36000, 36000));
    } else if (kind == "cylinder") {
        const Vec3d c = o.required_vec3("center");
        const double r = positive("radius"), h = positive("height");
        const std::string axis = o.choice("axis", std::string(1, char('x' + fresh.axis)), {"x", "y", "z"});
        sh = Shape::cylinder(c, r, h, axis[0] - 'x');
        sh.set_rotation(o.vec3("rotate", fresh.rotate_degrees, -36000, 36000));
    } else if (kind == "plane") {
        const Vec3d p = o.required_vec3("point"), n = o.required_vec3("normal");
        if (!(length(n) > 0)) o.fail(o.at("normal"), "expected a non-zero normal vector");
        sh = Shape::plane(p, n);
    } else {
        sh = parse_mesh_shape(o, dx, base_dir, warnings);
    }
    return sh;
}

/// `fixed_axes` / `fixed_rotation`: an array of "x", "y", "z" (fixed_rotation also true or false).
void parse_axes(Obj& m, const std::string& key, bool allow_bool, bool out[3]) {
    const json* v = m.find(key);
    if (!v) return;
    const std::string expected = std::string("expected ") + (allow_bool ? "true, false or " : "") +
                                 "an array of axis names \"x\", \"y\", \"z\", got ";
    if (allow_bool && v->is_boolean()) {
        for (int a = 0; a < 3; ++a) out[a] = v->get<bool>();
        return;
    }
    if (!v->is_array()) m.fail(m.at(key), expected + describe(*v));
    for (size_t i = 0; i < v->size(); ++i) {
        const json& e = (*v)[i];
        const std::string name = e.is_string() ? e.get<std::string>() : "";
        if (name != "x" && name != "y" && name != "z") m.fail(m.at(key) + "/" + std::to_string(i), expected + describe(e));
        out[name[0] - 'x'] = true;
    }
}

/// A rigid body's keys in its "motion" (geometry/rigid_body.h); its mass comes later, from
/// its shape (setup_rigid_body).
RigidBodySpec parse_rigid_body(Obj& m) {
    RigidBodySpec r;
    if (!m.has("density")) m.fail(m.at("density"), "missing required key 'density' (kg/m³, > 0) of a rigid body");
    r.density = m.number("density", 0, 0, 1e6, true);
    r.velocity = m.vec3("velocity", r.velocity, -1e4, 1e4);
    r.angular_velocity_degrees = m.vec3("angular_velocity", r.angular_velocity_degrees, -1e6, 1e6);
    parse_axes(m, "fixed_axes", false, r.fixed_axes);
    parse_axes(m, "fixed_rotation", true, r.fixed_rotation);
    r.restitution = m.number("restitution", r.restitution, 0, 1);
    r.friction = m.number("friction", r.friction, 0, 1);
    return r;
}

/// "keys" of a keyframed motion: a non-empty array with increasing times.
std::vector<Keyframe> parse_keyframes(Obj& m) {
    const json* keys = m.find("keys");
    if (!keys || !keys->is_array() || keys->empty())
        m.fail(m.at("keys"), "expected a non-empty array of keyframes {\"time\", \"translate\", \"rotate\"}");
    std::vector<Keyframe> out;
    for (size_t i = 0; i < keys->size(); ++i) {
        Obj k((*keys)[i], m.at("keys") + "/" + std::to_string(i), m.file());
        Keyframe kf;
        if (!k.has("time")) k.fail(k.at("time"), "missing required key 'time' (seconds)");
        kf.time = k.number("time", 0, 0, 1e9);
        if (!out.empty() && !(kf.time > out.back().time))
            k.fail(k.at("time"), "keyframe times must increase, got " + fmt_num(kf.time) + " after " + fmt_num(out.back().time));
        kf.translate = k.vec3("translate", kf.translate);
        kf.rotate_degrees = k.vec3("rotate", kf.rotate_degrees, -1e6, 1e6);
        k.finish();
        out.push_back(kf);
    }
    return out;
}

/// The names of "motion"'s "type", in the order of MotionKind.
const char* const kMotionTypes[] = {"static", "constant", "keyframes", "rigid"};
static_assert(int(MotionKind::Static) == 0 && int(MotionKind::Constant) == 1 && int(MotionKind::Keyframes) == 2 &&
              int(MotionKind::Rigid) == 3);

Motion parse_motion(Obj& m, bool allow_rigid = false) {
    Motion mo;
    const std::vector<std::string> types(std::begin(kMotionTypes), std::end(kMotionTypes) - (allow_rigid ? 0 : 1));
    const std::string type = m.choice("type", kMotionTypes[int(mo.kind)], types);
    if (type == "rigid") {
        mo.kind = MotionKind::Rigid;
        mo.rigid = parse_rigid_body(m);
    } else if (type == "constant") {
        mo.kind = MotionKind::Constant;
        mo.velocity = m.vec3("velocity", mo.velocity, -1e4, 1e4);
        mo.angular_velocity_degrees = m.vec3("angular_velocity", mo.angular_velocity_degrees, -1e6, 1e6);
    } else if (type == "keyframes") {
        mo.kind = MotionKind::Keyframes;
        mo.keys = parse_keyframes(m);
    }
    m.finish();
    return mo;
}

const char* kSideKeys[3][2] = {{"x_min", "x_max"}, {"y_min", "y_max"}, {"z_min", "z_max"}};

// ---- domain ----------------------------------------------------------------------------------

/// The cell size from "resolution" (an integer: cells along x, or [nx, ny, nz]) or "dx", for a
/// box of size L; neither: L.x / default_cells_x.
double parse_cell_size(Obj& d, const Vec3d& L, int default_cells_x) {
    const bool has_res = d.has("resolution"), has_dx = d.has("dx");
    if (has_res && has_dx) d.fail(d.at("dx"), "give either 'resolution' or 'dx', not both");
    if (has_dx) return d.number("dx", 0, 0, 1e6, true);
    if (!has_res) return L.x / default_cells_x;
    const json& r = *d.find("resolution");
    if (!r.is_array()) return L.x / double(d.integer_value(r, d.at("resolution"), 1, 4096));
    if (r.size() != 3) d.fail(d.at("resolution"), "expected an integer or an array of 3 integers, got " + describe(r));
    Index3 n;
    for (int a = 0; a < 3; ++a)
        n[a] = int(d.integer_value(r[size_t(a)], d.at("resolution") + "/" + std::to_string(a), 1, 4096));
    const double dx = L.x / n.x;
    for (int a = 1; a < 3; ++a)
        if (std::abs(L[a] / n[a] - dx) > 1e-6 * dx)
            d.fail(d.at("resolution") + "/" + std::to_string(a),
                   "cells must be cubes: (max - min) / resolution is " + fmt_num(L[a] / n[a]) +
                   " on axis " + std::to_string(a) + " but " + fmt_num(dx) + " on axis 0");
    return dx;
}

/// s.resolution from the domain's cell size: a whole number of cubic cells on every axis.
void parse_resolution(Obj& d, Scene& s) {
    const Vec3d L = s.domain_max - s.domain_min;
    const double dx = parse_cell_size(d, L, s.resolution.x);
    const std::string where = d.has("dx") ? d.at("dx") : d.at("resolution");
    for (int a = 0; a < 3; ++a) {
        const double cells = L[a] / dx;
        const long long n = std::llround(cells);
        if (n < 1 || std::abs(cells - double(n)) > 1e-6 * std::max(1.0, cells))
            d.fail(where, "the domain size " + fmt_num(L[a]) + " on axis " + std::to_string(a) +
                              " is not a whole number of cells of size " + fmt_num(dx));
        if (n > 4096) d.fail(where, "expected at most 4096 cells per axis, got " + std::to_string(n));
        s.resolution[a] = int(n);
    }
    if (s.resolution.count() > size_t(std::numeric_limits<int32_t>::max()))
        d.fail(d.at("resolution"), "expected fewer than 2^31 cells in all, got " + std::to_string(s.resolution.count()));
}

/// An inflow side, {"type": "inflow", "velocity": [u, v, w], "level": h, "viscosity": mu}; the
/// level is checked once gravity is known (check_inflow_levels).
InflowSide parse_inflow_side(Obj& in) {
    if (!in.has("type")) in.fail(in.at("type"), "missing required key 'type' (\"inflow\")");
    in.choice("type", "inflow", {"inflow"});
    InflowSide is;
    is.on = true;
    if (!in.has("velocity")) in.fail(in.at("velocity"), "missing required key 'velocity' (m/s, an array of 3 numbers)");
    is.velocity = in.vec3("velocity", {}, -1e4, 1e4);
    if (in.has("level")) is.level = in.number("level", 0, 0, 1e9);
    is.viscosity = in.number("viscosity", is.viscosity, 0, 1e7);
    in.finish();
    return is;
}

/// domain.sides: each side "wall", "open" or an inflow object.
DomainSides parse_sides(Obj& d) {
    DomainSides sides;
    if (!d.has("sides")) return sides;
    Obj sd = d.child("sides");
    for (int a = 0; a < 3; ++a)
        for (int side = 0; side < 2; ++side) {
            const char* key = kSideKeys[a][side];
            const json* v = sd.find(key);
            if (v && v->is_object()) {
                Obj in = sd.child(key);
                sides.inflow[a][side] = parse_inflow_side(in);
            } else {
                const std::string def = sides.open[a][side] ? "open" : "wall";
                sides.open[a][side] = sd.choice(key, def, {"wall", "open"}) == "open";
            }
        }
    sd.finish();
    return sides;
}

void parse_domain(Obj& top, Scene& s) {
    Obj d = top.child("domain");
    s.domain_min = d.vec3("min", s.domain_min);
    s.domain_max = d.vec3("max", s.domain_max);
    for (int a = 0; a < 3; ++a)
        if (!(s.domain_max[a] > s.domain_min[a]))
            d.fail(d.at("max") + "/" + std::to_string(a),
                   "expected max > min on every axis, got max " + fmt_num(s.domain_max[a]) + " <= min " + fmt_num(s.domain_min[a]));
    parse_resolution(d, s);
    s.sides = parse_sides(d);
    s.domain_friction = d.number("friction", s.domain_friction, 0, 1);
    d.finish();
}

/// An inflow's level is a height against gravity from the domain's lowest point: it needs
/// gravity and must lie within the domain.
void check_inflow_levels(const Obj& top, const Scene& s) {
    const double glen = length(s.gravity);
    double depth = 0;  // the domain's extent against gravity
    for (int a = 0; a < 3; ++a) depth += glen > 0 ? std::abs(s.gravity[a]) / glen * (s.domain_max[a] - s.domain_min[a]) : 0;
    for (int a = 0; a < 3; ++a)
        for (int side = 0; side < 2; ++side) {
            const InflowSide& is = s.sides.inflow[a][side];
            if (!is.on || !is.level) continue;
            const std::string where = std::string("/domain/sides/") + kSideKeys[a][side] + "/level";
            if (!(glen > 0)) top.fail(where, "an inflow's level is measured against gravity, and gravity is zero; leave 'level' out to fill the whole side");
            if (*is.level > depth * (1 + 1e-12))
                top.fail(where, "expected a level within the domain, at most " + fmt_num(depth) + " m above its lowest point, got " +
                                    fmt_num(*is.level));
        }
}

// ---- solver ----------------------------------------------------------------------------------

/// solver.density_control; its 0 bounds are derived from particles_per_cell (read before).
void parse_density_control(Obj& so, SolverSettings& v) {
    Obj dc = so.child("density_control");
    v.density_control = dc.boolean("enabled", v.density_control);
    v.min_particles_per_cell = int(dc.integer("min_particles_per_cell", v.min_particles_per_cell, 0, 4096));
    v.max_particles_per_cell = int(dc.integer("max_particles_per_cell", v.max_particles_per_cell, 0, 4096));
    if (v.resolved_min_particles() > v.resolved_max_particles())
        dc.fail(dc.at("min_particles_per_cell"), "expected at most max_particles_per_cell (" +
                                                     std::to_string(v.resolved_max_particles()) + "), got " +
                                                     std::to_string(v.resolved_min_particles()));
    dc.finish();
}

LevelSetParams parse_level_set(Obj& so) {
    LevelSetParams p;
    Obj ls = so.child("level_set");
    p.kernel_radius = ls.number("kernel_radius", p.kernel_radius, 0.5, 4.0);
    p.particle_radius = ls.number("particle_radius", p.particle_radius, 0, 2.0, true);
    p.surface_tolerance = ls.number("surface_tolerance", p.surface_tolerance, 0, 2.0);
    ls.finish();
    return p;
}

/// solver.narrow_band (after solver.level_set: the band needs the tracked surface).
void parse_narrow_band(Obj& so, SolverSettings& v) {
    Obj nb = so.child("narrow_band");
    v.narrow_band = nb.boolean("enabled", v.narrow_band);
    v.narrow_band_width = nb.number("width", v.narrow_band_width, 3.0, 64.0);
    if (v.narrow_band && v.level_set.surface_tolerance <= 0)
        nb.fail(nb.at("enabled"), "the narrow band needs the tracked surface (solver.level_set.surface_tolerance > 0), "
                                  "which carries the deep liquid's surface");
    nb.finish();
}

/// The narrow band's deep liquid has no particles to say which liquid it is: one viscosity for all.
void check_narrow_band(Obj& top, const Scene& s) {
    if (!s.solver.narrow_band) return;
    std::vector<double> mu;
    for (const LiquidSource& l : s.liquids) mu.push_back(l.viscosity);
    for (const Source& src : s.sources) mu.push_back(src.viscosity);
    for (int a = 0; a < 3; ++a)
        for (int side = 0; side < 2; ++side)
            if (s.sides.inflow[a][side].on) mu.push_back(s.sides.inflow[a][side].viscosity);
    for (double m : mu)
        if (m != mu.front())
            top.fail("/solver/narrow_band/enabled", "the narrow band's deep liquid carries one viscosity, and the liquids, sources "
                                                    "and inflow sides have several; give them one, or turn the band off");
}

/// solver.pressure, and solver.cut_cells (read between ghost_fluid and theta_min, the order in
/// which their errors are reported).
void parse_pressure(Obj& so, SolverSettings& v) {
    Obj pr = so.child("pressure");
    v.pressure_solver = pr.choice("solver", name_of(v.pressure_solver), {"mic0pcg", "mgpcg"}) == "mgpcg"
                            ? PressureSolverKind::Mgpcg : PressureSolverKind::Mic0Pcg;
    v.pressure_tolerance = pr.number("tolerance", v.pressure_tolerance, 0, 0.1, true);
    v.pressure_max_iterations = int(pr.integer("max_iterations", v.pressure_max_iterations, 1, 1000000));
    v.pressure_warm_start = pr.boolean("warm_start", v.pressure_warm_start);
    v.ghost_fluid = pr.boolean("ghost_fluid", v.ghost_fluid);
    v.cut_cells = so.boolean("cut_cells", v.cut_cells);
    v.theta_min = pr.number("theta_min", v.theta_min, 0, 0.5, true);
    pr.finish();
}

/// solver.viscosity: the implicit viscosity solve's stopping rule.
void parse_viscosity_solve(Obj& so, SolverSettings& v) {
    Obj vs = so.child("viscosity");
    v.viscosity_tolerance = vs.number("tolerance", v.viscosity_tolerance, 0, 0.1, true);
    v.viscosity_max_iterations = int(vs.integer("max_iterations", v.viscosity_max_iterations, 1, 1000000));
    vs.finish();
}

SolverSettings parse_solver(Obj& top) {
    SolverSettings v;
    Obj so = top.child("solver");
    const std::string transfer = so.choice("transfer", name_of(v.transfer), {"flip", "pic", "apic"});
    v.transfer = transfer == "pic" ? TransferKind::Pic : (transfer == "apic" ? TransferKind::Apic : TransferKind::Flip);
    v.flip_ratio = so.number("flip_ratio", v.flip_ratio, 0, 1);
    const std::string adv = so.choice("advection", name_of(v.advection), {"euler", "rk2", "rk3", "rk4"});
    v.advection = adv == "euler" ? AdvectionScheme::Euler : adv == "rk2" ? AdvectionScheme::RK2
                : adv == "rk3" ? AdvectionScheme::RK3 : AdvectionScheme::RK4;
    v.cfl = so.number("cfl", v.cfl, 0, 50, true);
    v.max_substeps = int(so.integer("max_substeps", v.max_substeps, 1, 100000));
    const std::string runaway = so.choice("runaway", name_of(v.runaway), {"stop", "clamp", "remove"});
    v.runaway = runaway == "clamp" ? RunawayPolicy::Clamp : runaway == "remove" ? RunawayPolicy::Remove : RunawayPolicy::Stop;
    if (so.has("fixed_dt")) v.fixed_dt = so.number("fixed_dt", 0, 0, 10, true);
    v.particles_per_cell = int(so.integer("particles_per_cell", v.particles_per_cell, 1, 64));
    v.seed = uint64_t(so.integer("seed", (long long)v.seed, 0, (1ll << 53)));
    v.jitter = so.number("jitter", v.jitter, 0, 1);
    v.density = so.number("density", v.density, 0, 1e6, true);
    v.extrapolation_layers = int(so.integer("extrapolation_layers", v.extrapolation_layers, 0, 64));
    v.volume_correction = so.boolean("volume_correction", v.volume_correction);
    v.upkeep_rate = so.number("upkeep_rate", v.upkeep_rate, 0, 10000, true);
    parse_density_control(so, v);
    if (v.extrapolation_layers == 0) v.extrapolation_layers = v.resolved_extrapolation_layers();  // 0: from cfl
    v.level_set = parse_level_set(so);
    parse_narrow_band(so, v);
    parse_pressure(so, v);
    v.color_diffusion = so.number("color_diffusion", v.color_diffusion, 0, 10);
    v.surface_tension = so.number("surface_tension", v.surface_tension, 0, 100);
    parse_viscosity_solve(so, v);
    so.finish();
    return v;
}

// ---- liquids, obstacles, sources, sinks, forces ----------------------------------------------

/// Calls parse(o) for the object o of each element of the top-level array `key`, an array of
/// `what`; an absent key is an empty array.
template <class F>
void for_each_element(Obj& top, const std::string& key, const std::string& what, F&& parse) {
    const json* arr = top.find(key);
    if (!arr) return;
    if (!arr->is_array()) top.fail(top.at(key), "expected an array of " + what + ", got " + describe(*arr));
    for (size_t i = 0; i < arr->size(); ++i) {
        Obj o((*arr)[i], top.at(key) + "/" + std::to_string(i), top.file());
        parse(o);
    }
}

LiquidSource parse_liquid(Obj& o, Scene& s, const std::string& base_dir) {
    LiquidSource src;
    src.shape = parse_shape(o, s.grid().dx, base_dir, s.warnings);
    src.velocity = o.vec3("velocity", src.velocity, -1e4, 1e4);
    src.angular_velocity = o.vec3("angular_velocity", src.angular_velocity, -1e5, 1e5);
    if (o.has("center")) src.center = o.vec3("center", {});
    if (o.has("color")) src.color = o.vec3("color", {}, 0, 1);
    src.viscosity = o.number("viscosity", src.viscosity, 0, 1e7);
    o.finish();
    return src;
}

/// A rigid body (geometry/rigid_body.h) turns about its centre of mass, from its shape, and
/// must start inside the domain.
void setup_rigid_body(Obj& o, Obstacle& obs, const Scene& s) {
    if (o.has("pivot")) o.fail(o.at("pivot"), "a rigid body turns about its centre of mass; remove 'pivot'");
    RigidBodySpec& r = obs.motion.rigid;
    r.set_shape(obs.shape);
    if (!(r.mass.volume > 0)) o.fail(o.at("motion"), "the rigid body's shape has no volume");
    Vec3d lo, hi;
    obs.shape.bounds(lo, hi);
    for (int a = 0; a < 3; ++a)
        if (lo[a] < s.domain_min[a] || hi[a] > s.domain_max[a])
            o.fail(o.at("motion"), "a rigid body must start inside the domain; its bounds reach " +
                                       fmt_num(lo[a] < s.domain_min[a] ? lo[a] : hi[a]) + " m along " +
                                       std::string(1, char('x' + a)) + ", outside [" + fmt_num(s.domain_min[a]) +
                                       ", " + fmt_num(s.domain_max[a]) + "]");
    obs.pivot = r.mass.center;
    obs.motion.body = initial_state(r);
}

Obstacle parse_obstacle(Obj& o, Scene& s, const std::string& base_dir) {
    Obstacle obs;
    obs.shape = parse_shape(o, s.grid().dx, base_dir, s.warnings);
    obs.pivot = o.vec3("pivot", obs.shape.kind == ShapeKind::Plane ? obs.shape.point : obs.shape.center);
    obs.friction = o.number("friction", obs.friction, 0, 1);
    if (o.has("motion")) {
        Obj m = o.child("motion");
        obs.motion = parse_motion(m, true);
        if (obs.shape.kind == ShapeKind::Plane && obs.motion.kind != MotionKind::Static)
            o.fail(o.at("motion"), "a plane obstacle cannot move (it is unbounded); use a box");
    }
    if (obs.rigid()) setup_rigid_body(o, obs, s);
    o.finish();
    return obs;
}

/// "start" and "end" of a source, sink or force field (stages/sources.h): active for
/// start <= t < end. `start` and `end` hold the defaults on entry.
void parse_time_window(Obj& o, double& start, double& end) {
    start = o.number("start", start, 0, 1e9);
    if (o.has("end")) {
        end = o.number("end", 0, 0, 1e9);
        if (!(end > start)) o.fail(o.at("end"), "expected end > start (" + fmt_num(start) + " s), got " + fmt_num(end));
    }
}

/// A source's or sink's "pivot" (default: its shape's centre) and "motion".
void parse_pivot_and_motion(Obj& o, const Shape& shape, Motion& motion, Vec3d& pivot) {
    pivot = o.vec3("pivot", shape.center);
    if (o.has("motion")) {
        Obj m = o.child("motion");
        motion = parse_motion(m);
    }
}

/// A source or sink must reach into the domain (where its motion puts it at its start).
void check_reaches_domain(Obj& o, const Scene& s, const Shape& shape, const Motion& motion, const Vec3d& pivot,
                          double start, const std::string& what) {
    if (shape.kind == ShapeKind::Plane) o.fail(o.at("shape"), "a " + what + " cannot be a plane (it is unbounded); use a box");
    Vec3d lo, hi;
    shape.bounds(lo, hi);
    const RigidTransform at = motion.at(start, pivot);
    Vec3d wlo{1e300, 1e300, 1e300}, whi{-1e300, -1e300, -1e300};
    for (int c = 0; c < 8; ++c) {
        const Vec3d w = at.apply(Vec3d(c & 1 ? hi.x : lo.x, c & 2 ? hi.y : lo.y, c & 4 ? hi.z : lo.z));
        for (int a = 0; a < 3; ++a) { wlo[a] = std::min(wlo[a], w[a]); whi[a] = std::max(whi[a], w[a]); }
    }
    for (int a = 0; a < 3; ++a)
        if (!(whi[a] > s.domain_min[a] && wlo[a] < s.domain_max[a]))
            o.fail(o.ptr(), "the " + what + " lies outside the domain (its bounds on axis " + std::to_string(a) + " are [" +
                                fmt_num(wlo[a]) + ", " + fmt_num(whi[a]) + "], the domain's [" + fmt_num(s.domain_min[a]) + ", " +
                                fmt_num(s.domain_max[a]) + "])");
}

Source parse_source(Obj& o, Scene& s, const std::string& base_dir) {
    Source src;
    src.shape = parse_shape(o, s.grid().dx, base_dir, s.warnings);
    src.velocity = o.vec3("velocity", src.velocity, -1e4, 1e4);
    parse_time_window(o, src.start, src.end);
    parse_pivot_and_motion(o, src.shape, src.motion, src.pivot);
    src.add_motion_velocity = o.boolean("add_motion_velocity", src.add_motion_velocity);
    if (o.has("color")) src.color = o.vec3("color", {}, 0, 1);
    src.viscosity = o.number("viscosity", src.viscosity, 0, 1e7);
    check_reaches_domain(o, s, src.shape, src.motion, src.pivot, src.start, "source");
    o.finish();
    return src;
}

Sink parse_sink(Obj& o, Scene& s, const std::string& base_dir) {
    Sink sink;
    sink.shape = parse_shape(o, s.grid().dx, base_dir, s.warnings);
    parse_time_window(o, sink.start, sink.end);
    parse_pivot_and_motion(o, sink.shape, sink.motion, sink.pivot);
    check_reaches_domain(o, s, sink.shape, sink.motion, sink.pivot, sink.start, "sink");
    o.finish();
    return sink;
}

/// A force field (stages/forces.h): point, vortex or drag, its time window and region.
ForceField parse_force(Obj& o, Scene& s, const std::string& base_dir) {
    ForceField f;
    if (!o.has("type")) o.fail(o.at("type"), "missing required key 'type' (\"point\", \"vortex\" or \"drag\")");
    const std::string type = o.choice("type", "point", {"point", "vortex", "drag"});
    auto required_number = [&](const char* key, double lo, double hi) {
        if (!o.has(key)) o.fail(o.at(key), std::string("missing required key '") + key + "'");
        return o.number(key, 0, lo, hi);
    };
    if (type == "drag") {
        f.kind = ForceKind::Drag;
        f.wind = o.vec3("wind", f.wind, -1e4, 1e4);
        f.rate = required_number("rate", 0, 1e6);
    } else {
        f.kind = type == "point" ? ForceKind::Point : ForceKind::Vortex;
        f.center = o.required_vec3("center");
        f.strength = required_number("strength", -1e6, 1e6);
        f.falloff = o.number("falloff", f.falloff, 0, 1e9);
        if (f.kind == ForceKind::Vortex) {
            const Vec3d axis = o.vec3("axis", f.axis);
            if (!(length(axis) > 0)) o.fail(o.at("axis"), "expected a non-zero axis vector");
            f.axis = axis / length(axis);
            if (std::abs(length(axis) - 1.0) < 1e-12) f.axis = axis;  // kept as given, for the round trip
        }
    }
    parse_time_window(o, f.start, f.end);
    if (o.has("region")) {
        Obj r = o.child("region");
        if (!r.has("shape")) r.fail(r.at("shape"), "missing required key 'shape' (\"box\" or \"sphere\")");
        r.choice("shape", "box", {"box", "sphere"});
        f.region = parse_shape(r, s.grid().dx, base_dir, s.warnings);
        r.finish();
    }
    o.finish();
    return f;
}

// ---- output ----------------------------------------------------------------------------------

/// output.particle_attributes: "affine" (APIC's velocity gradient) and the attribute bits.
void parse_particle_attributes(Obj& out, const SolverSettings& solver, OutputSettings& o) {
    const json* pa = out.find("particle_attributes");
    if (!pa) return;
    const std::string where = out.at("particle_attributes");
    const char* names = "\"affine\", \"age\", \"source\", \"id\", \"color\"";
    if (!pa->is_array()) out.fail(where, std::string("expected an array of attribute names (") + names + "), got " + describe(*pa));
    for (size_t i = 0; i < pa->size(); ++i) {
        const json& a = (*pa)[i];
        const std::string p = where + "/" + std::to_string(i);
        const std::string name = a.is_string() ? a.get<std::string>() : "";
        if (name == "affine") {
            if (!solver.apic())
                out.fail(p, "\"affine\" is APIC's velocity gradient: it needs solver.transfer \"apic\", not \"" +
                                name_of(solver.transfer) + "\"");
            o.particle_affine = true;
        } else if (name == "age") {
            o.particle_attributes |= kAttrAge;
        } else if (name == "source") {
            o.particle_attributes |= kAttrSource;
        } else if (name == "id") {
            o.particle_attributes |= kAttrId;
        } else if (name == "color") {
            o.particle_attributes |= kAttrColor;
        } else {
            out.fail(p, std::string("expected one of ") + names + ", got " + describe(a));
        }
    }
}

SurfaceSettings parse_surface(Obj& out) {
    SurfaceSettings su;
    Obj sf = out.child("surface");
    su.enabled = sf.boolean("enabled", su.enabled);
    su.format = sf.choice("format", name_of(su.format), {"ply", "obj"}) == "obj" ? MeshFormat::Obj : MeshFormat::Ply;
    su.resolution_scale = int(sf.integer("resolution_scale", su.resolution_scale, 1, 8));
    su.kernel_radius = sf.number("kernel_radius", su.kernel_radius, 0.5, 4.0);
    su.particle_radius = sf.number("particle_radius", su.particle_radius, 0.05, 2.0);
    if (su.particle_radius >= su.kernel_radius)
        sf.fail(sf.at("particle_radius"), "expected a particle_radius below kernel_radius (" +
                                               fmt_num(su.kernel_radius) + "), got " + fmt_num(su.particle_radius));
    su.smoothing = int(sf.integer("smoothing", su.smoothing, 0, 100));
    su.preserve_volume = sf.boolean("preserve_volume", su.preserve_volume);
    su.thin_sheets = sf.boolean("thin_sheets", su.thin_sheets);
    sf.finish();
    return su;
}

/// output.preview and its camera; the camera's target defaults to the domain's centre.
PreviewSettings parse_preview(Obj& out, const Scene& s) {
    PreviewSettings pr;
    Obj pv = out.child("preview");
    pr.enabled = pv.boolean("enabled", pr.enabled);
    pr.width = int(pv.integer("width", pr.width, 16, 8192));
    pr.height = int(pv.integer("height", pr.height, 16, 8192));
    pr.samples = int(pv.integer("samples", pr.samples, 1, 1024));
    pr.movie = pv.boolean("movie", pr.movie);
    Obj cam = pv.child("camera");
    if (cam.has("position")) pr.camera_position = cam.vec3("position", {});
    if (cam.has("target")) pr.camera_target = cam.vec3("target", {});
    // The camera must look somewhere else than where it is.
    if (pr.camera_position) {
        const Vec3d target = pr.camera_target ? *pr.camera_target : (s.domain_min + s.domain_max) * 0.5;
        if (!(length(*pr.camera_position - target) > 1e-9 * length(s.domain_max - s.domain_min)))
            cam.fail(cam.at(pr.camera_target ? "target" : "position"),
                     "expected the camera position and target (default: the domain's centre) to differ, got the same point");
    }
    pr.fov = cam.number("fov", pr.fov, 1, 170);
    cam.finish();
    pv.finish();
    return pr;
}

/// output.whitewater: rates and times not negative, each range's min below its max.
WhitewaterSettings parse_whitewater(Obj& out) {
    WhitewaterSettings w;
    Obj o = out.child("whitewater");
    w.enabled = o.boolean("enabled", w.enabled);
    w.time_step = o.number("time_step", w.time_step, 0, 1, true);
    w.max_particles = int(o.integer("max_particles", w.max_particles, 0, 1000000000));
    w.lifetime = o.number("lifetime", w.lifetime, 0, 1e6);
    w.trapped_air_rate = o.number("trapped_air_rate", w.trapped_air_rate, 0, 1e9);
    w.wave_crest_rate = o.number("wave_crest_rate", w.wave_crest_rate, 0, 1e9);
    auto range = [&](const char* lo_key, const char* hi_key, double& lo, double& hi) {
        lo = o.number(lo_key, lo, 0, 1e9);
        hi = o.number(hi_key, hi, 0, 1e9);
        if (!(lo < hi)) o.fail(o.at(hi_key), std::string("expected ") + hi_key + " above " + lo_key + " (" + fmt_num(lo) + "), got " + fmt_num(hi));
    };
    range("vorticity_min", "vorticity_max", w.vorticity_min, w.vorticity_max);
    range("curvature_min", "curvature_max", w.curvature_min, w.curvature_max);
    range("energy_min", "energy_max", w.energy_min, w.energy_max);
    w.buoyancy = o.number("buoyancy", w.buoyancy, 0, 1000);
    w.drag = o.number("drag", w.drag, 0, 1);
    o.finish();
    return w;
}

OutputSettings parse_output(Obj& top, const Scene& s) {
    OutputSettings o;
    Obj out = top.child("output");
    o.fps = out.number("fps", o.fps, 0, 10000, true);
    o.frames = int(out.integer("frames", o.frames, 0, 1000000));
    o.particles = out.boolean("particles", o.particles);
    parse_particle_attributes(out, s.solver, o);
    o.particle_format = out.choice("particle_format", name_of(o.particle_format), {"ply", "vdb"}) == "vdb" ? ParticleFormat::Vdb : ParticleFormat::Ply;
    o.particle_half_velocity = out.choice("particle_velocity", o.particle_half_velocity ? "half" : "float", {"float", "half"}) == "half";
    if (o.particle_half_velocity && o.particle_format != ParticleFormat::Vdb)
        out.fail(out.at("particle_velocity"), "expected output.particle_format \"vdb\" with output.particle_velocity \"half\" "
                                              "(PLY has no half floats: its velocities are float)");
    // Surfaces and previews are made from the particle frames: a colour given anywhere is
    // carried and written.
    bool coloured = false;
    for (const LiquidSource& l : s.liquids) coloured = coloured || l.color;
    for (const Source& src : s.sources) coloured = coloured || src.color;
    if (coloured) o.particle_attributes |= kAttrColor;
    o.surface = parse_surface(out);
    o.vdb = out.boolean("vdb", o.vdb);
    o.vdb_pressure = out.boolean("vdb_pressure", o.vdb_pressure);
    o.vtk = out.boolean("vtk", o.vtk);
    o.checkpoint_every = int(out.integer("checkpoint_every", o.checkpoint_every, 0, 1000000));
    o.preview = parse_preview(out, s);
    o.whitewater = parse_whitewater(out);
    if (o.whitewater.enabled && !o.vdb)
        out.fail(out.at("vdb"), "expected output.vdb true with output.whitewater.enabled: whitewater is computed from the "
                                "VDB's velocity and surface");
    out.finish();
    return o;
}

// ---- checks across sections ------------------------------------------------------------------

/// A fixed time step, and the capillary limit of surface tension, must let a frame at
/// output.fps fit in solver.max_substeps.
void check_substeps_per_frame(const Obj& top, const Scene& s) {
    if (s.solver.fixed_dt) {
        const double per_frame = std::ceil((1.0 / s.output.fps) / *s.solver.fixed_dt - 1e-9);
        if (per_frame > s.solver.max_substeps)
            top.fail("/solver/fixed_dt", "fixed_dt " + fmt_num(*s.solver.fixed_dt) + " needs " + fmt_num(per_frame) +
                                            " substeps per frame at " + fmt_num(s.output.fps) +
                                            " fps, more than max_substeps = " + std::to_string(s.solver.max_substeps));
    }
    if (s.solver.surface_tension > 0) {
        // The capillary limit (stages/surface_tension.h) must fit a frame in max_substeps.
        const double limit = kCapillarySafety * capillary_dt(s.solver.density, s.grid().dx, s.solver.surface_tension);
        const double per_frame = std::ceil((1.0 / s.output.fps) / limit - 1e-9);
        if (per_frame > s.solver.max_substeps)
            top.fail("/solver/surface_tension", "surface tension " + fmt_num(s.solver.surface_tension) + " N/m at dx " +
                                                    fmt_num(s.grid().dx) + " m limits the substep to " + fmt_num(limit) + " s, so a frame at " +
                                                    fmt_num(s.output.fps) + " fps needs " + fmt_num(per_frame) +
                                                    " substeps, more than max_substeps = " + std::to_string(s.solver.max_substeps) +
                                                    "; raise solver.max_substeps or output.fps");
    }
}

/// A frame pattern in a mesh path (a deforming mesh) is for obstacles without a motion; their
/// frames are read now that output.frames is known.
void read_deforming_obstacles(const Obj& top, Scene& s) {
    auto no_pattern = [&](const Shape& sh, const std::string& where) {
        if (sh.kind == ShapeKind::Mesh && sh.placement.path.find("{frame") != std::string::npos)
            top.fail(where + "/path", "a frame pattern (a deforming mesh) is for obstacles only; give one mesh file");
    };
    for (size_t i = 0; i < s.liquids.size(); ++i) no_pattern(s.liquids[i].shape, "/liquids/" + std::to_string(i));
    for (size_t i = 0; i < s.sources.size(); ++i) no_pattern(s.sources[i].shape, "/sources/" + std::to_string(i));
    for (size_t i = 0; i < s.sinks.size(); ++i) no_pattern(s.sinks[i].shape, "/sinks/" + std::to_string(i));
    for (size_t i = 0; i < s.obstacles.size(); ++i) {
        Obstacle& o = s.obstacles[i];
        if (o.shape.kind != ShapeKind::Mesh || o.shape.placement.path.find("{frame") == std::string::npos) continue;
        const std::string where = "/obstacles/" + std::to_string(i);
        if (o.motion.kind != MotionKind::Static)
            top.fail(where + "/motion", "a deforming mesh (a frame pattern in 'path') moves by its frames; remove 'motion'");
        o.shape.sequence = read_mesh_sequence(o.shape.placement, s.output.frames, s.output.fps, s.grid().dx);
    }
}

/// The sections in the order their errors are reported; unknown top-level keys last.
Scene scene_from_json(const json& root, const std::string& file, const std::string& default_name,
                       const std::string& base_dir) {
    Scene s;
    Obj top(root, "", file);
    s.name = top.string("name", default_name);
    if (s.name.empty() || s.name.find('/') != std::string::npos || s.name == "." || s.name == "..")
        top.fail("/name", "expected a non-empty name without '/', got \"" + s.name + "\"");
    parse_domain(top, s);
    s.gravity = top.vec3("gravity", s.gravity, -1e4, 1e4);
    check_inflow_levels(top, s);
    s.solver = parse_solver(top);
    for_each_element(top, "liquids", "liquid shapes", [&](Obj& o) { s.liquids.push_back(parse_liquid(o, s, base_dir)); });
    for_each_element(top, "obstacles", "obstacle shapes", [&](Obj& o) { s.obstacles.push_back(parse_obstacle(o, s, base_dir)); });
    for_each_element(top, "sources", "sources", [&](Obj& o) { s.sources.push_back(parse_source(o, s, base_dir)); });
    for_each_element(top, "sinks", "sinks", [&](Obj& o) { s.sinks.push_back(parse_sink(o, s, base_dir)); });
    for_each_element(top, "forces", "force fields", [&](Obj& o) { s.forces.push_back(parse_force(o, s, base_dir)); });
    s.output = parse_output(top, s);
    check_narrow_band(top, s);
    check_substeps_per_frame(top, s);
    read_deforming_obstacles(top, s);
    top.finish();
    return s;
}

}  // namespace

Override parse_override(const std::string& arg) {
    const size_t eq = arg.find('=');
    if (eq == std::string::npos || eq == 0)
        throw InputError("--set", "", "expected KEY=VALUE (for example solver.flip_ratio=0.6), got '" + arg + "'");
    return {arg.substr(0, eq), arg.substr(eq + 1)};
}

Scene parse_scene(const std::string& text, const std::string& file, const std::vector<Override>& overrides,
                  const std::string& default_name) {
    json root;
    if (text.empty()) {
        root = json::object();
    } else {
        try {
            root = json::parse(text, nullptr, true, /*ignore_comments=*/true);
        } catch (const json::parse_error& e) {
            std::string what = e.what();
            const size_t pos = what.find("syntax error");
            throw InputError(file, line_col(text, e.byte),
                             "JSON syntax error: " + (pos != std::string::npos ? what.substr(pos + 13) : what));
        } catch (const json::out_of_range& e) {
            // A number too large for a double ("number overflow parsing '1e999'"); the parser
            // gives no position, so it is found by its text.
            const std::string what = e.what();
            const size_t q = what.find('\''), q2 = what.rfind('\'');
            const std::string number = q != std::string::npos && q2 > q ? what.substr(q + 1, q2 - q - 1) : "";
            const size_t at = number.empty() ? std::string::npos : text.find(number);
            throw InputError(file, at != std::string::npos ? line_col(text, at + 1) : "",
                             "number out of range: " + (number.empty() ? what : "'" + number + "' does not fit a double"));
        }
    }
    for (const Override& o : overrides) apply_override(root, o, file);
    std::string base = std::filesystem::path(file).parent_path().string();
    return scene_from_json(root, file, default_name, base.empty() ? "." : base);
}

Scene load_scene_file(const std::string& path, const std::vector<Override>& overrides) {
    namespace fs = std::filesystem;
    const std::string text = read_input_file(path, "scene");
    if (text.find_first_not_of(" \t\r\n") == std::string::npos)
        throw InputError(path, "1:1", "the scene file is empty; expected a JSON object");
    return parse_scene(text, path, overrides, fs::path(path).stem().string());
}

Scene default_scene(const std::vector<Override>& overrides) {
    const Scene d = default_dam_break(64);
    json j = json::parse(scene_to_json(d));
    // Settings derived from others are derived again after the overrides (a --set of
    // particles_per_cell or cfl must not keep the default's derived numbers).
    j["solver"].erase("extrapolation_layers");
    j["solver"]["density_control"].erase("min_particles_per_cell");
    j["solver"]["density_control"].erase("max_particles_per_cell");
    for (const Override& o : overrides) apply_override(j, o, "<built-in dam_break>");
    return scene_from_json(j, "<built-in dam_break>", "dam_break", ".");
}

namespace {
using ojson = nlohmann::ordered_json;  // keep the documented key order in scene.json
ojson vec(const Vec3d& v) { return ojson::array({v.x, v.y, v.z}); }

ojson shape_json(const Shape& sh) {
    switch (sh.kind) {
    case ShapeKind::Box:
        return {{"shape", "box"}, {"min", vec(sh.min)}, {"max", vec(sh.max)}, {"rotate", vec(sh.rotate_degrees)}};
    case ShapeKind::Sphere:
        return {{"shape", "sphere"}, {"center", vec(sh.center)}, {"radius", sh.radius}};
    case ShapeKind::Ellipsoid:
        return {{"shape", "ellipsoid"}, {"center", vec(sh.center)}, {"radii", vec(sh.radii)}, {"rotate", vec(sh.rotate_degrees)}};
    case ShapeKind::Cylinder:
        return {{"shape", "cylinder"}, {"center", vec(sh.center)}, {"radius", sh.radius}, {"height", sh.height},
                {"axis", std::string(1, char('x' + sh.axis))}, {"rotate", vec(sh.rotate_degrees)}};
    case ShapeKind::Plane:
        return {{"shape", "plane"}, {"point", vec(sh.point)}, {"normal", vec(sh.normal)}};
    case ShapeKind::Mesh:
        return {{"shape", "mesh"}, {"path", sh.placement.path}, {"scale", vec(sh.placement.scale)},
                {"rotate", vec(sh.placement.rotate_degrees)}, {"translate", vec(sh.placement.translate)}};
    }
    return {};
}
ojson axes_json(const bool fixed[3]) {
    ojson a = ojson::array();
    for (int i = 0; i < 3; ++i)
        if (fixed[i]) a.push_back(std::string(1, char('x' + i)));
    return a;
}

ojson motion_json(const Motion& m) {
    if (m.kind == MotionKind::Rigid) {
        const RigidBodySpec& r = m.rigid;
        return {{"type", "rigid"}, {"density", r.density}, {"velocity", vec(r.velocity)},
                {"angular_velocity", vec(r.angular_velocity_degrees)}, {"fixed_axes", axes_json(r.fixed_axes)},
                {"fixed_rotation", axes_json(r.fixed_rotation)}, {"restitution", r.restitution}, {"friction", r.friction}};
    }
    if (m.kind == MotionKind::Constant)
        return {{"type", "constant"}, {"velocity", vec(m.velocity)}, {"angular_velocity", vec(m.angular_velocity_degrees)}};
    if (m.kind == MotionKind::Keyframes) {
        ojson keys = ojson::array();
        for (const Keyframe& k : m.keys)
            keys.push_back({{"time", k.time}, {"translate", vec(k.translate)}, {"rotate", vec(k.rotate_degrees)}});
        return {{"type", "keyframes"}, {"keys", keys}};
    }
    return {{"type", "static"}};
}
}  // namespace

std::string scene_to_json(const Scene& s) {
    ojson j;
    j["name"] = s.name;
    j["domain"] = {{"min", vec(s.domain_min)}, {"max", vec(s.domain_max)},
                   {"resolution", ojson::array({s.resolution.x, s.resolution.y, s.resolution.z})}};
    ojson sides;
    for (int a = 0; a < 3; ++a)
        for (int side = 0; side < 2; ++side) {
            const InflowSide& in = s.sides.inflow[a][side];
            if (in.on) {
                ojson o = {{"type", "inflow"}, {"velocity", vec(in.velocity)}};
                if (in.level) o["level"] = *in.level;
                if (in.viscosity > 0) o["viscosity"] = in.viscosity;
                sides[kSideKeys[a][side]] = o;
            } else {
                sides[kSideKeys[a][side]] = s.sides.open[a][side] ? "open" : "wall";
            }
        }
    j["domain"]["sides"] = sides;
    if (s.domain_friction > 0) j["domain"]["friction"] = s.domain_friction;
    j["gravity"] = vec(s.gravity);
    const SolverSettings& v = s.solver;
    ojson so = {{"transfer", std::string(to_string(v.transfer))},
               {"flip_ratio", v.flip_ratio},
               {"advection", std::string(to_string(v.advection))},
               {"cfl", v.cfl},
               {"max_substeps", v.max_substeps},
               {"runaway", std::string(to_string(v.runaway))},
               {"particles_per_cell", v.particles_per_cell},
               {"seed", v.seed},
               {"jitter", v.jitter},
               {"density", v.density},
               {"extrapolation_layers", v.resolved_extrapolation_layers()},
               {"volume_correction", v.volume_correction},
               {"upkeep_rate", v.upkeep_rate},
               {"density_control", {{"enabled", v.density_control},
                                    {"min_particles_per_cell", v.resolved_min_particles()},
                                    {"max_particles_per_cell", v.resolved_max_particles()}}},
               {"level_set", {{"kernel_radius", v.level_set.kernel_radius}, {"particle_radius", v.level_set.particle_radius},
                              {"surface_tolerance", v.level_set.surface_tolerance}}},
               {"pressure", {{"solver", std::string(to_string(v.pressure_solver))},
                             {"tolerance", v.pressure_tolerance},
                             {"max_iterations", v.pressure_max_iterations},
                             {"warm_start", v.pressure_warm_start},
                             {"ghost_fluid", v.ghost_fluid},
                             {"theta_min", v.theta_min}}}};
    so["cut_cells"] = v.cut_cells;
    // Written only when on, so the resolved scenes (and checkpoint keys) of runs without it are
    // the text they were before the key existed.
    if (v.narrow_band) so["narrow_band"] = {{"enabled", true}, {"width", v.narrow_band_width}};
    if (v.color_diffusion > 0) so["color_diffusion"] = v.color_diffusion;
    if (v.surface_tension > 0) so["surface_tension"] = v.surface_tension;
    // Written only when set, so checkpoints of runs from before the key still resume.
    if (const SolverSettings d; v.viscosity_tolerance != d.viscosity_tolerance || v.viscosity_max_iterations != d.viscosity_max_iterations)
        so["viscosity"] = {{"tolerance", v.viscosity_tolerance}, {"max_iterations", v.viscosity_max_iterations}};
    so["fixed_dt"] = v.fixed_dt ? ojson(*v.fixed_dt) : ojson(nullptr);
    j["solver"] = so;
    ojson lq = ojson::array();
    for (const LiquidSource& l : s.liquids) {
        ojson o = shape_json(l.shape);
        o["velocity"] = vec(l.velocity);
        // Written only when set, so the resolved scenes (and checkpoint keys) of runs without a
        // rotation are the text they were before the key existed.
        if (l.angular_velocity != Vec3d()) o["angular_velocity"] = vec(l.angular_velocity);
        if (l.center) o["center"] = vec(*l.center);
        if (l.color) o["color"] = vec(*l.color);
        if (l.viscosity > 0) o["viscosity"] = l.viscosity;
        lq.push_back(o);
    }
    j["liquids"] = lq;
    ojson ob = ojson::array();
    for (const Obstacle& obs : s.obstacles) {
        ojson o = shape_json(obs.shape);
        if (!obs.rigid()) o["pivot"] = vec(obs.pivot);  // a body turns about its centre of mass
        if (obs.friction > 0) o["friction"] = obs.friction;  // only when set: older resolved scenes stay as they were
        o["motion"] = motion_json(obs.motion);
        ob.push_back(o);
    }
    j["obstacles"] = ob;
    // Written only when there are any, so the resolved scenes of runs without them read as before.
    auto window = [](ojson& o, double start, double end) {
        o["start"] = start;
        if (end < kForever) o["end"] = end;
    };
    if (!s.sources.empty()) {
        ojson sr = ojson::array();
        for (const Source& src : s.sources) {
            ojson o = shape_json(src.shape);
            o["velocity"] = vec(src.velocity);
            window(o, src.start, src.end);
            o["pivot"] = vec(src.pivot);
            o["motion"] = motion_json(src.motion);
            o["add_motion_velocity"] = src.add_motion_velocity;
            if (src.color) o["color"] = vec(*src.color);
            if (src.viscosity > 0) o["viscosity"] = src.viscosity;
            sr.push_back(o);
        }
        j["sources"] = sr;
    }
    if (!s.sinks.empty()) {
        ojson sk = ojson::array();
        for (const Sink& sink : s.sinks) {
            ojson o = shape_json(sink.shape);
            window(o, sink.start, sink.end);
            o["pivot"] = vec(sink.pivot);
            o["motion"] = motion_json(sink.motion);
            sk.push_back(o);
        }
        j["sinks"] = sk;
    }
    if (!s.forces.empty()) {
        ojson fs = ojson::array();
        for (const ForceField& f : s.forces) {
            ojson o;
            if (f.kind == ForceKind::Drag) {
                o = {{"type", "drag"}, {"wind", vec(f.wind)}, {"rate", f.rate}};
            } else {
                o = {{"type", f.kind == ForceKind::Point ? "point" : "vortex"}, {"center", vec(f.center)}, {"strength", f.strength},
                     {"falloff", f.falloff}};
                if (f.kind == ForceKind::Vortex) o["axis"] = vec(f.axis);
            }
            window(o, f.start, f.end);
            if (f.region) o["region"] = shape_json(*f.region);
            fs.push_back(o);
        }
        j["forces"] = fs;
    }
    const SurfaceSettings& su = s.output.surface;
    j["output"] = {{"fps", s.output.fps}, {"frames", s.output.frames}, {"particles", s.output.particles},
                   {"surface", {{"enabled", su.enabled}, {"format", std::string(to_string(su.format))},
                                {"resolution_scale", su.resolution_scale}, {"kernel_radius", su.kernel_radius},
                                {"particle_radius", su.particle_radius}, {"smoothing", su.smoothing},
                                {"preserve_volume", su.preserve_volume}, {"thin_sheets", su.thin_sheets}}},
                   {"vdb", s.output.vdb}};
    if (s.output.vtk) j["output"]["vtk"] = true;
    if (s.output.particle_format != ParticleFormat::Ply) j["output"]["particle_format"] = name_of(s.output.particle_format);
    if (s.output.particle_half_velocity) j["output"]["particle_velocity"] = "half";
    if (s.output.vdb_pressure) j["output"]["vdb_pressure"] = true;
    j["output"]["checkpoint_every"] = s.output.checkpoint_every;
    ojson attrs = ojson::array();
    if (s.output.particle_affine) attrs.push_back("affine");
    const uint32_t pa = s.output.particle_attributes;
    for (const auto& [bit, name] : {std::pair{kAttrAge, "age"}, std::pair{kAttrSource, "source"}, std::pair{kAttrId, "id"},
                                    std::pair{kAttrColor, "color"}})
        if (pa & bit) attrs.push_back(name);
    j["output"]["particle_attributes"] = attrs;
    const PreviewSettings& pr = s.output.preview;
    j["output"]["preview"] = {{"enabled", pr.enabled}, {"width", pr.width}, {"height", pr.height}, {"samples", pr.samples},
                              {"movie", pr.movie},
                              {"camera", {{"position", pr.camera_position ? vec(*pr.camera_position) : ojson(nullptr)},
                                          {"target", pr.camera_target ? vec(*pr.camera_target) : ojson(nullptr)},
                                          {"fov", pr.fov}}}};
    const WhitewaterSettings& w = s.output.whitewater;
    j["output"]["whitewater"] = {{"enabled", w.enabled}, {"time_step", w.time_step}, {"max_particles", w.max_particles},
                                 {"lifetime", w.lifetime}, {"trapped_air_rate", w.trapped_air_rate},
                                 {"wave_crest_rate", w.wave_crest_rate}, {"vorticity_min", w.vorticity_min},
                                 {"vorticity_max", w.vorticity_max}, {"curvature_min", w.curvature_min},
                                 {"curvature_max", w.curvature_max}, {"energy_min", w.energy_min},
                                 {"energy_max", w.energy_max}, {"buoyancy", w.buoyancy}, {"drag", w.drag}};
    return j.dump(2, ' ', false, ojson::error_handler_t::replace) + "\n";
}

}  // namespace flipsim::io

#include "whitewater/whitewater_files.h"

#include <bit>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "flipsim/core/error.h"
#include "io/input_file.h"
#include "io/output.h"
#include "surface/frame_outputs.h"
#include "surface/surface.h"

namespace flipsim::whitewater {

static_assert(std::endian::native == std::endian::little, "PLY writer assumes a little-endian host");

namespace {
constexpr size_t kStride = 6 * 4 + 1 + 4;  // x y z vx vy vz, type, life
const char* kHeaderProps =
    "property float x\nproperty float y\nproperty float z\nproperty float vx\nproperty float vy\nproperty float vz\n"
    "property uchar type\nproperty float life\n";
}  // namespace

std::string frame_name(int frame) { return io::frame_file_name("whitewater", frame, "ply"); }

std::string encode_ply(const Diffuse& d, const std::string& comment) {
    std::ostringstream h;
    h << "ply\nformat binary_little_endian 1.0\n";
    if (!comment.empty()) h << "comment " << comment << "\n";
    h << "element vertex " << d.size() << "\n" << kHeaderProps << "end_header\n";
    std::string out = h.str();
    size_t at = out.size();
    out.resize(at + d.size() * kStride);
    for (size_t q = 0; q < d.size(); ++q) {
        const float f[6] = {d.x[q], d.y[q], d.z[q], d.vx[q], d.vy[q], d.vz[q]};
        std::memcpy(&out[at], f, 24);
        out[at + 24] = char(d.type[q]);
        std::memcpy(&out[at + 25], &d.life[q], 4);
        at += kStride;
    }
    return out;
}

Diffuse read_ply(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(path, "", io::cannot_open("whitewater PLY file"));
    return read_ply(in, path);
}

Diffuse read_ply(std::istream& in, const std::string& path) {
    std::string line, props;
    size_t n = 0;
    bool ended = false, binary = false, counted = false;
    while (std::getline(in, line)) {
        if (line == "end_header") { ended = true; break; }
        std::istringstream ls(line);
        std::string w;
        ls >> w;
        if (w == "format") binary = line == "format binary_little_endian 1.0";
        else if (w == "element") {
            std::string e;
            ls >> e >> n;
            if (e != "vertex" || !ls || counted) throw InputError(path, "", "expected one 'element vertex N'");
            counted = true;
        } else if (w == "property") props += line + "\n";
    }
    if (!ended || !binary || !counted || props != kHeaderProps)
        throw InputError(path, "", "not a flipsim whitewater PLY (binary little-endian, float x y z vx vy vz, uchar type, float life)");
    const std::streamoff body = in.tellg();
    in.seekg(0, std::ios::end);
    const double have = double(in.tellg() - body);
    in.seekg(body);
    if (double(n) * double(kStride) > have)
        throw InputError(path, "", "the header announces " + std::to_string(n) + " particles, more than the file holds");
    Diffuse d;
    std::string bytes(n * kStride, '\0');
    in.read(bytes.data(), std::streamsize(bytes.size()));
    if (!in) throw InputError(path, "", "file ends early");
    for (size_t q = 0; q < n; ++q) {
        float f[6], life;
        std::memcpy(f, &bytes[q * kStride], 24);
        std::memcpy(&life, &bytes[q * kStride + 25], 4);
        const uint8_t t = uint8_t(bytes[q * kStride + 24]);
        if (t > kBubble) throw InputError(path, "particle " + std::to_string(q), "type " + std::to_string(t) + " (expected 0, 1 or 2)");
        d.push({f[0], f[1], f[2]}, {f[3], f[4], f[5]}, Type(t), life);
    }
    return d;
}

Fields read_fields(const std::string& out_dir, const Scene& scene, int frame) {
    const std::string path = (std::filesystem::path(out_dir) / surface::vdb_frame_name(frame)).string();
    std::error_code ec;
    if (!std::filesystem::exists(path, ec))
        throw InputError(path, "", "missing: whitewater is made from each frame's VDB (output.vdb true)");
    const GridSpec g = scene.grid();
    Fields f;
    f.grid = g;
    surface::CellVelocity v;
    if (!surface::read_vdb_velocity(path, g, v))
        throw InputError(path, "", "has no velocity grid \"v\" on the scene's cells: whitewater needs it");
    // Stepping reads the fields at any cell: dense here (17 B a cell, two frames at a time).
    f.v.assign(g.cell_count(), {0, 0, 0});
    f.active.assign(g.cell_count(), 0);
    v.for_each([&](int i, int j, int k, const std::array<float, 3>& value) {
        f.v[g.cell_index(i, j, k)] = value;
        f.active[g.cell_index(i, j, k)] = 1;
    });
    surface::TrackedSurface tracked;
    surface::CellScalar phi;
    if (surface::read_vdb_tracked(path, g, tracked))
        f.phi.assign(tracked.phi.data(), tracked.phi.data() + tracked.phi.count());
    else if (surface::read_vdb_surface_at_cells(path, g, phi))
        f.phi = std::move(phi.v);
    else
        throw InputError(path, "", "has no level set \"surface_tracked\" or \"surface\": whitewater needs the liquid's surface");
    return f;
}

FrameStepper::FrameStepper(std::string out_dir, const Scene& scene, int frame, bool missing_is_empty)
    : out_(std::move(out_dir)), scene_(scene), frame_(frame) {
    fields_ = read_fields(out_, scene_, frame_);
    if (frame_ > 0) {
        const std::string path = (std::filesystem::path(out_) / frame_name(frame_)).string();
        std::error_code ec;
        if (missing_is_empty && !std::filesystem::exists(path, ec)) return;
        if (!std::filesystem::exists(path, ec))
            throw InputError(path, "", "missing: whitewater of frame " + std::to_string(frame_ + 1) +
                                           " goes on from this frame's (start at frame 0 or 1 to make them all)");
        diffuse_ = read_ply(path);
    }
}

namespace {
void write_frame(const std::string& out_dir, int frame, double time, const Diffuse& d) {
    char comment[96];
    std::snprintf(comment, sizeof comment, "flipsim whitewater frame %d time %.9g", frame, time);
    io::write_file_atomic((std::filesystem::path(out_dir) / frame_name(frame)).string(), encode_ply(d, comment));
}
}  // namespace

void FrameStepper::for_preview(std::vector<std::array<float, 3>>& positions, std::vector<uint8_t>& types) const {
    positions.resize(diffuse_.size());
    for (size_t q = 0; q < diffuse_.size(); ++q) positions[q] = {diffuse_.x[q], diffuse_.y[q], diffuse_.z[q]};
    types = diffuse_.type;
}

Counts FrameStepper::write_first() const {
    write_frame(out_, frame_, frame_ / scene_.output.fps, diffuse_);
    return count(diffuse_);
}

Counts FrameStepper::step() {
    Fields next = read_fields(out_, scene_, frame_ + 1);
    const double fps = scene_.output.fps;
    advance(scene_, fields_, next, frame_ / fps, (frame_ + 1) / fps, frame_ + 1, diffuse_);
    fields_ = std::move(next);
    ++frame_;
    write_frame(out_, frame_, frame_ / fps, diffuse_);
    return count(diffuse_);
}

}  // namespace flipsim::whitewater

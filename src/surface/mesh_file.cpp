#include "surface/mesh_file.h"

#include <bit>
#include <charconv>
#include <cstring>
#include <fstream>
#include <sstream>
#include <vector>

#include "flipsim/core/error.h"
#include "io/input_file.h"
#include "io/output.h"

namespace flipsim::surface {

static_assert(std::endian::native == std::endian::little, "PLY writer assumes a little-endian host");

static const char* kVertexProps[6] = {"x", "y", "z", "nx", "ny", "nz"};

namespace {

/// Bytes handed to a sink in pieces of about 1 MiB, so a file streams from the mesh instead of
/// being encoded whole first (a 256³ frame's surface PLY is hundreds of MB).
template <class Sink>
class Chunked {
  public:
    explicit Chunked(Sink& sink) : sink_(sink) { buf_.reserve(kSize + 4096); }
    /// Room for n more bytes at the end, flushing first when the piece is full.
    char* grow(size_t n) {
        if (buf_.size() + n > kSize) flush();
        const size_t at = buf_.size();
        buf_.resize(at + n);
        return &buf_[at];
    }
    void append(const char* d, size_t n) { std::memcpy(grow(n), d, n); }
    void append(const std::string& t) { append(t.data(), t.size()); }
    void append(char c) { *grow(1) = c; }
    void flush() {
        if (!buf_.empty()) sink_(buf_.data(), buf_.size());
        buf_.clear();
    }

  private:
    static constexpr size_t kSize = size_t(1) << 20;
    Sink& sink_;
    std::string buf_;
};

template <class Sink>
void emit_mesh_ply(const SurfaceMesh& m, const std::string& comment, Sink& sink) {
    std::ostringstream h;
    h << "ply\nformat binary_little_endian 1.0\n";
    if (!comment.empty()) h << "comment " << comment << "\n";
    h << "element vertex " << m.positions.size() << "\n";
    for (const char* p : kVertexProps) h << "property float " << p << "\n";
    const bool moving = !m.velocities.empty();
    if (moving) h << "property float vx\nproperty float vy\nproperty float vz\n";
    const bool colored = !m.colors.empty();
    if (colored) h << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
    h << "element face " << m.triangles.size() << "\nproperty list uchar int vertex_indices\nend_header\n";
    Chunked<Sink> out(sink);
    out.append(h.str());
    const size_t stride = 24 + (moving ? 12 : 0) + (colored ? 3 : 0);
    for (size_t i = 0; i < m.positions.size(); ++i) {
        char* at = out.grow(stride);
        std::memcpy(at, m.positions[i].data(), 12);
        std::memcpy(at + 12, m.normals[i].data(), 12);
        if (moving) std::memcpy(at + 24, m.velocities[i].data(), 12);
        if (colored) std::memcpy(at + (moving ? 36 : 24), m.colors[i].data(), 3);
    }
    for (const auto& t : m.triangles) {
        char* at = out.grow(13);
        at[0] = char(3);
        const int32_t idx[3] = {int32_t(t[0]), int32_t(t[1]), int32_t(t[2])};
        std::memcpy(at + 1, idx, 12);
    }
    out.flush();
}

template <class Sink>
void emit_mesh_obj(const SurfaceMesh& m, const std::string& comment, Sink& sink) {
    Chunked<Sink> out(sink);
    if (!comment.empty()) out.append("# " + comment + "\n");
    char buf[32];
    auto put = [&](float v) {
        // Shortest round-trip form: a reader gets the same float back.
        auto r = std::to_chars(buf, buf + sizeof buf, v);
        out.append(buf, size_t(r.ptr - buf));
    };
    auto triple = [&](const char* tag, const std::array<float, 3>& v, const std::array<uint8_t, 3>* rgb = nullptr) {
        out.append(tag, std::strlen(tag));
        for (int a = 0; a < 3; ++a) { out.append(' '); put(v[size_t(a)]); }
        // Vertex colours as the common extension "v x y z r g b" (r, g, b in [0, 1]; Blender
        // reads them), each the byte's exact float.
        if (rgb)
            for (int a = 0; a < 3; ++a) { out.append(' '); put(color_of_byte((*rgb)[size_t(a)])); }
        out.append('\n');
    };
    for (size_t i = 0; i < m.positions.size(); ++i) triple("v", m.positions[i], m.colors.empty() ? nullptr : &m.colors[i]);
    for (const auto& n : m.normals) triple("vn", n);
    for (const auto& t : m.triangles) {
        out.append('f');
        for (uint32_t v : t) {
            const std::string s = std::to_string(v + 1);
            out.append(' ');
            out.append(s);
            out.append("//", 2);
            out.append(s);
        }
        out.append('\n');
    }
    out.flush();
}

}  // namespace

std::string encode_mesh_ply(const SurfaceMesh& m, const std::string& comment) {
    std::string bytes;
    auto sink = [&](const char* d, size_t n) { bytes.append(d, n); };
    emit_mesh_ply(m, comment, sink);
    return bytes;
}

std::string encode_mesh_obj(const SurfaceMesh& m, const std::string& comment) {
    std::string bytes;
    auto sink = [&](const char* d, size_t n) { bytes.append(d, n); };
    emit_mesh_obj(m, comment, sink);
    return bytes;
}

void write_mesh_file(const std::string& path, const SurfaceMesh& m, MeshFormat format, const std::string& comment) {
    io::AtomicFile f(path);
    auto sink = [&](const char* d, size_t n) { f.write(d, n); };
    if (format == MeshFormat::Obj) emit_mesh_obj(m, comment, sink);
    else emit_mesh_ply(m, comment, sink);
    f.commit();
}

SurfaceMesh read_mesh_ply(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(path, "", io::cannot_open("PLY file"));
    return read_mesh_ply(in, path);
}

SurfaceMesh read_mesh_ply(std::istream& in, const std::string& path) {
    std::string line;
    size_t nv = 0, nf = 0;
    int lineno = 0;
    bool binary = false, ended = false;
    std::vector<std::string> props;  // the vertex and face properties, in order
    while (std::getline(in, line)) {
        ++lineno;
        if (line == "end_header") { ended = true; break; }
        std::istringstream ls(line);
        std::string w, e;
        ls >> w;
        if (w == "format") { ls >> e; binary = e == "binary_little_endian"; }
        if (w == "property") props.push_back(line);
        if (w == "element") {
            size_t c = 0;
            ls >> e >> c;
            if (e == "vertex") nv = c;
            else if (e == "face") nf = c;
            else throw InputError(path, std::to_string(lineno), "unexpected element '" + e + "'");
        }
    }
    if (!binary || !ended) throw InputError(path, "", "not a binary little-endian PLY surface mesh");
    std::vector<std::string> expected;
    for (const char* p : kVertexProps) expected.push_back(std::string("property float ") + p);
    const bool moving = props.size() > 6 && props[6] == "property float vx";
    if (moving)
        for (const char* c : {"vx", "vy", "vz"}) expected.push_back(std::string("property float ") + c);
    const bool colored = props.size() == expected.size() + 4;
    if (colored)
        for (const char* c : {"red", "green", "blue"}) expected.push_back(std::string("property uchar ") + c);
    expected.push_back("property list uchar int vertex_indices");
    if (props != expected)
        throw InputError(path, "", "expected the properties a flipsim surface mesh has (float x y z nx ny nz, optionally float vx "
                                   "vy vz, optionally uchar red green blue, list uchar int vertex_indices)");
    const size_t stride = 24 + (moving ? 12 : 0) + (colored ? 3 : 0);
    // The counts must fit the bytes that follow, before anything is allocated for them.
    const std::streamoff body = in.tellg();
    in.seekg(0, std::ios::end);
    const double have = double(in.tellg() - body);
    in.seekg(body);
    if (double(nv) * double(stride) + double(nf) * 13 > have)
        throw InputError(path, "", "the header announces " + std::to_string(nv) + " vertices and " + std::to_string(nf) +
                                       " triangles, more than the file holds");
    SurfaceMesh m;
    m.positions.resize(nv);
    m.normals.resize(nv);
    if (colored) m.colors.resize(nv);
    if (moving) m.velocities.resize(nv);
    for (size_t i = 0; i < nv; ++i) {
        in.read(reinterpret_cast<char*>(m.positions[i].data()), 12);
        in.read(reinterpret_cast<char*>(m.normals[i].data()), 12);
        if (moving) in.read(reinterpret_cast<char*>(m.velocities[i].data()), 12);
        if (colored) in.read(reinterpret_cast<char*>(m.colors[i].data()), 3);
    }
    m.triangles.resize(nf);
    for (size_t i = 0; i < nf; ++i) {
        unsigned char k = 0;
        int32_t idx[3];
        in.read(reinterpret_cast<char*>(&k), 1);
        in.read(reinterpret_cast<char*>(idx), 12);
        if (!in || k != 3) throw InputError(path, "", "face " + std::to_string(i) + " is not a triangle or the file ends early");
        for (int a = 0; a < 3; ++a) {
            if (idx[a] < 0 || size_t(idx[a]) >= nv) throw InputError(path, "", "face " + std::to_string(i) + " has a vertex index out of range");
            m.triangles[i][size_t(a)] = uint32_t(idx[a]);
        }
    }
    if (!in) throw InputError(path, "", "file ends early");
    return m;
}

SurfaceMesh read_mesh_obj(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(path, "", io::cannot_open("OBJ file"));
    return read_mesh_obj(in, path);
}

SurfaceMesh read_mesh_obj(std::istream& in, const std::string& path) {
    SurfaceMesh m;
    std::string line;
    int lineno = 0;
    while (std::getline(in, line)) {
        ++lineno;
        if (line.empty() || line[0] == '#') continue;
        const char* p = line.data();
        const char* end = p + line.size();
        auto fail = [&](const std::string& what) { throw InputError(path, std::to_string(lineno), what); };
        auto skip = [&] { while (p < end && *p == ' ') ++p; };
        auto number = [&](float& v) {
            skip();
            const auto r = std::from_chars(p, end, v);
            if (r.ec != std::errc()) fail("expected a number");
            p = r.ptr;
        };
        if (line.rfind("v ", 0) == 0 || line.rfind("vn ", 0) == 0) {
            const bool normal = line[1] == 'n';
            p += normal ? 3 : 2;
            std::array<float, 3> v{};
            for (float& c : v) number(c);
            skip();
            if (!normal && p != end) {  // a vertex colour: r g b in [0, 1], each a byte's float
                std::array<float, 3> rgb{};
                for (float& c : rgb) number(c);
                skip();
                if (p != end) fail("expected 3 numbers, or 6 with a colour");
                std::array<uint8_t, 3> b{};
                for (int a = 0; a < 3; ++a) {
                    b[size_t(a)] = color_byte(rgb[size_t(a)]);
                    if (color_of_byte(b[size_t(a)]) != rgb[size_t(a)]) fail("expected a vertex colour of whole 255ths in [0, 1]");
                }
                if (m.colors.size() != m.positions.size()) fail("a vertex colour after vertices without one");
                m.colors.push_back(b);
            } else if (!normal && !m.colors.empty()) {
                fail("a vertex without a colour after vertices with one");
            }
            if (p != end) fail("expected 3 numbers");
            (normal ? m.normals : m.positions).push_back(v);
        } else if (line.rfind("f ", 0) == 0) {
            p += 2;
            std::array<uint32_t, 3> t{};
            for (uint32_t& c : t) {
                skip();
                uint32_t a = 0, b = 0;
                auto r = std::from_chars(p, end, a);
                if (r.ec != std::errc() || r.ptr + 2 > end || r.ptr[0] != '/' || r.ptr[1] != '/') fail("expected a face corner 'a//a'");
                r = std::from_chars(r.ptr + 2, end, b);
                if (r.ec != std::errc() || a != b || a == 0) fail("expected a face corner 'a//a' with one index from 1");
                p = r.ptr;
                c = a - 1;
            }
            skip();
            if (p != end) fail("expected a triangle (3 corners)");
            m.triangles.push_back(t);
        } else {
            fail("expected 'v', 'vn' or 'f' (a flipsim surface OBJ)");
        }
    }
    if (m.normals.size() != m.positions.size()) throw InputError(path, "", "expected one normal per vertex");
    for (const auto& t : m.triangles)
        for (uint32_t v : t)
            if (v >= m.positions.size()) throw InputError(path, "", "a face has a vertex index out of range");
    return m;
}

}  // namespace flipsim::surface

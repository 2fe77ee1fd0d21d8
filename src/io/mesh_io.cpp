#include "io/mesh_io.h"

#include <algorithm>
#include <bit>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>

#include "flipsim/core/error.h"
#include "io/input_file.h"

namespace flipsim::io {

namespace {

std::string lower(std::string s) {
    for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
    return s;
}

std::string at_line(size_t line) { return std::to_string(line); }

/// Splits text into lines, remembering 1-based numbers; strips '\r'.
struct Lines {
    explicit Lines(const std::string& t) : text(t) {}
    bool next(std::string_view& out) {
        if (pos >= text.size()) return false;
        size_t e = text.find('\n', pos);
        if (e == std::string::npos) e = text.size();
        out = std::string_view(text).substr(pos, e - pos);
        if (!out.empty() && out.back() == '\r') out.remove_suffix(1);
        pos = e + 1;
        ++number;
        return true;
    }
    const std::string& text;
    size_t pos = 0, number = 0;
};

/// The whitespace-separated tokens of `s`, into `out` (reused, so a row costs no allocation).
void tokens(std::string_view s, std::vector<std::string_view>& out) {
    out.clear();
    size_t i = 0;
    while (i < s.size()) {
        while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) ++i;
        size_t j = i;
        while (j < s.size() && !std::isspace(static_cast<unsigned char>(s[j]))) ++j;
        if (j > i) out.push_back(s.substr(i, j - i));
        i = j;
    }
}

double parse_double(std::string_view t, const std::string& file, size_t line, const char* what) {
    double v = 0;
    std::string s(t);  // strtod accepts "nan"/"inf", which we report as such below
    char* end = nullptr;
    v = std::strtod(s.c_str(), &end);
    if (s.empty() || end != s.c_str() + s.size())
        throw InputError(file, at_line(line), std::string("expected a number for ") + what + ", got '" + s + "'");
    if (!std::isfinite(v))
        throw InputError(file, at_line(line), std::string(what) + " is not finite ('" + s + "')");
    return v;
}

long long parse_int(std::string_view t, const std::string& file, size_t line, const char* what) {
    long long v = 0;
    const auto r = std::from_chars(t.data(), t.data() + t.size(), v);
    if (r.ec != std::errc() || r.ptr != t.data() + t.size())
        throw InputError(file, at_line(line), std::string("expected an integer for ") + what + ", got '" + std::string(t) + "'");
    return v;
}

void check_finite(const Vec3d& v, const std::string& file, const std::string& where) {
    if (!std::isfinite(v.x) || !std::isfinite(v.y) || !std::isfinite(v.z))
        throw InputError(file, where, "vertex coordinate is not finite (NaN or Inf)");
}

void add_polygon(TriangleMesh& m, const std::vector<uint32_t>& poly) {
    for (size_t q = 1; q + 1 < poly.size(); ++q) m.triangles.push_back({poly[0], poly[q], poly[q + 1]});
}

// ---------------------------------------------------------------------------------------- OBJ
TriangleMesh read_obj(const std::string& file, const std::string& text) {
    TriangleMesh m;
    std::vector<std::vector<long long>> faces;  // indices are checked once every vertex is known
    std::vector<size_t> face_lines;
    Lines lines(text);
    std::string_view l;
    std::vector<std::string_view> t;
    while (lines.next(l)) {
        tokens(l, t);
        if (t.empty() || t[0][0] == '#') continue;
        if (t[0] == "v") {
            if (t.size() < 4) throw InputError(file, at_line(lines.number), "expected 'v x y z', got '" + std::string(l) + "'");
            m.vertices.push_back({parse_double(t[1], file, lines.number, "vertex x"),
                                  parse_double(t[2], file, lines.number, "vertex y"),
                                  parse_double(t[3], file, lines.number, "vertex z")});
        } else if (t[0] == "f") {
            if (t.size() < 4) throw InputError(file, at_line(lines.number), "a face needs at least 3 vertices, got '" + std::string(l) + "'");
            std::vector<long long> f;
            for (size_t q = 1; q < t.size(); ++q) {
                const std::string_view idx = t[q].substr(0, t[q].find('/'));  // v, v/vt, v//vn, v/vt/vn
                long long v = parse_int(idx, file, lines.number, "a face's vertex index");
                if (v == 0) throw InputError(file, at_line(lines.number), "vertex index 0 is invalid (OBJ indices start at 1)");
                if (v < 0) {  // relative to the vertices read so far
                    v += (long long)m.vertices.size() + 1;
                    if (v < 1) throw InputError(file, at_line(lines.number), "relative vertex index " + std::string(idx) +
                                                                                  " reaches before the first vertex");
                }
                f.push_back(v);
            }
            faces.push_back(std::move(f));
            face_lines.push_back(lines.number);
        }
        // vt, vn, o, g, s, usemtl, mtllib, l, ...: not geometry we need
    }
    std::vector<uint32_t> poly;
    for (size_t q = 0; q < faces.size(); ++q) {
        poly.clear();
        for (long long v : faces[q]) {
            if (v > (long long)m.vertices.size())
                throw InputError(file, at_line(face_lines[q]), "vertex index " + std::to_string(v) + " is out of range (the file has " +
                                                                   std::to_string(m.vertices.size()) + " vertices)");
            poly.push_back(uint32_t(v - 1));
        }
        add_polygon(m, poly);
    }
    return m;
}

// ---------------------------------------------------------------------------------------- PLY
enum class PlyType { I8, U8, I16, U16, I32, U32, F32, F64 };
int ply_size(PlyType t) {
    switch (t) {
    case PlyType::I8: case PlyType::U8: return 1;
    case PlyType::I16: case PlyType::U16: return 2;
    case PlyType::I32: case PlyType::U32: case PlyType::F32: return 4;
    default: return 8;
    }
}
bool ply_type(std::string_view s, PlyType& t) {
    static const std::pair<const char*, PlyType> names[] = {
        {"char", PlyType::I8}, {"int8", PlyType::I8}, {"uchar", PlyType::U8}, {"uint8", PlyType::U8},
        {"short", PlyType::I16}, {"int16", PlyType::I16}, {"ushort", PlyType::U16}, {"uint16", PlyType::U16},
        {"int", PlyType::I32}, {"int32", PlyType::I32}, {"uint", PlyType::U32}, {"uint32", PlyType::U32},
        {"float", PlyType::F32}, {"float32", PlyType::F32}, {"double", PlyType::F64}, {"float64", PlyType::F64}};
    for (const auto& [n, ty] : names)
        if (s == n) { t = ty; return true; }
    return false;
}

struct PlyProperty {
    std::string name;
    bool list = false;
    PlyType count_type = PlyType::U8, type = PlyType::F32;
};
struct PlyElement {
    std::string name;
    size_t count = 0;
    size_t line = 0;  // where the header declares it
    std::vector<PlyProperty> props;
};

/// A header name as a message can show it: a corrupt header may hold any byte.
std::string printable(std::string_view s) {
    std::string out;
    for (const unsigned char c : s) {
        if (c >= 0x20 && c < 0x7f) {
            out += char(c);
        } else {
            char b[8];
            std::snprintf(b, sizeof b, "\\x%02x", unsigned(c));
            out += b;
        }
    }
    return out;
}

/// The fewest bytes one row of `e` can take: in binary its scalars and its lists' length
/// fields; in ASCII one character and one separator a value (a list at least its length).
size_t min_row_bytes(const PlyElement& e, bool ascii) {
    size_t n = 0;
    for (const PlyProperty& p : e.props) n += ascii ? 2 : size_t(ply_size(p.list ? p.count_type : p.type));
    return n;
}

/// Refuses a header whose element counts cannot fit the `have` bytes after it, before a row
/// is read: the reader's time and memory then follow the file's size, not the counts a
/// (corrupt or hostile) header claims. A row with no properties holds nothing, so a count
/// of them is refused too (it would cost time while reading no byte).
void check_ply_counts(const std::vector<PlyElement>& elems, bool ascii, size_t have, const std::string& file) {
    const size_t slack = ascii ? 1 : 0;  // an ASCII file's last value needs no separator
    size_t need = 0;                     // at least this much data for the elements so far
    for (const PlyElement& e : elems) {
        if (e.count == 0) continue;
        const size_t row = min_row_bytes(e, ascii);
        const std::string what = std::to_string(e.count) + " rows of element '" + printable(e.name) + "'";
        if (row == 0)
            throw InputError(file, at_line(e.line), "the header declares " + what + " but no properties for them (a row would hold nothing)");
        if (e.count > (have + slack - need) / row)
            throw InputError(file, at_line(e.line), "the header declares " + what + " of at least " + std::to_string(row) + (row == 1 ? " byte" : " bytes") + " each, but only " +
                                                       std::to_string(have - std::min(need, have)) + " bytes of data are left for them (a corrupt or truncated file)");
        need += e.count * row;
    }
}

TriangleMesh read_ply(const std::string& file, const std::string& text) {
    Lines lines(text);
    std::string_view l;
    if (!lines.next(l) || l != "ply") throw InputError(file, "1", "not a PLY file: the first line must be 'ply'");
    std::string format;
    std::vector<PlyElement> elems;
    size_t format_line = 0;
    std::vector<std::string_view> tk;
    while (true) {
        if (!lines.next(l)) throw InputError(file, at_line(lines.number), "the PLY header has no 'end_header' line");
        tokens(l, tk);
        if (tk.empty() || tk[0] == "comment" || tk[0] == "obj_info") continue;
        if (tk[0] == "end_header") break;
        if (tk[0] == "format") {
            if (tk.size() < 2) throw InputError(file, at_line(lines.number), "expected 'format <ascii|binary_little_endian|binary_big_endian> 1.0'");
            format = std::string(tk[1]);
            format_line = lines.number;
        } else if (tk[0] == "element") {
            if (tk.size() != 3) throw InputError(file, at_line(lines.number), "expected 'element <name> <count>'");
            const long long c = parse_int(tk[2], file, lines.number, "the element count");
            if (c < 0) throw InputError(file, at_line(lines.number), "element count must be >= 0");
            elems.push_back({std::string(tk[1]), size_t(c), lines.number, {}});
        } else if (tk[0] == "property") {
            if (elems.empty()) throw InputError(file, at_line(lines.number), "'property' before any 'element'");
            PlyProperty p;
            if (tk.size() == 5 && tk[1] == "list") {
                p.list = true;
                if (!ply_type(tk[2], p.count_type) || !ply_type(tk[3], p.type))
                    throw InputError(file, at_line(lines.number), "unknown PLY property type in '" + printable(l) + "'");
                p.name = std::string(tk[4]);
            } else if (tk.size() == 3) {
                if (!ply_type(tk[1], p.type)) throw InputError(file, at_line(lines.number), "unknown PLY property type '" + printable(tk[1]) + "'");
                p.name = std::string(tk[2]);
            } else {
                throw InputError(file, at_line(lines.number), "expected 'property <type> <name>' or 'property list <type> <type> <name>'");
            }
            elems.back().props.push_back(p);
        } else {
            throw InputError(file, at_line(lines.number), "unexpected PLY header line '" + printable(l) + "'");
        }
    }
    if (format != "ascii" && format != "binary_little_endian" && format != "binary_big_endian")
        throw InputError(file, at_line(format_line ? format_line : 2), "unsupported PLY format '" + printable(format) +
                                                                            "' (expected ascii, binary_little_endian or binary_big_endian)");
    const bool ascii = format == "ascii";
    const bool swap = (format == "binary_big_endian") != (std::endian::native == std::endian::big);
    size_t pos = std::min(lines.pos, text.size());  // binary data starts right after the header's last newline
    check_ply_counts(elems, ascii, text.size() - pos, file);

    // Where a value is, for a message: its line in ASCII, its element and row in binary.
    auto where_of = [&](const PlyElement& e, size_t row, size_t line) {
        return ascii ? at_line(line) : printable(e.name) + " " + std::to_string(row);
    };
    auto read_binary = [&](PlyType t) -> double {
        const size_t n = size_t(ply_size(t));
        unsigned char b[8];
        std::memcpy(b, text.data() + pos, n);
        pos += n;
        if (swap) std::reverse(b, b + n);
        switch (t) {
        case PlyType::I8: { int8_t v; std::memcpy(&v, b, 1); return v; }
        case PlyType::U8: return b[0];
        case PlyType::I16: { int16_t v; std::memcpy(&v, b, 2); return v; }
        case PlyType::U16: { uint16_t v; std::memcpy(&v, b, 2); return v; }
        case PlyType::I32: { int32_t v; std::memcpy(&v, b, 4); return v; }
        case PlyType::U32: { uint32_t v; std::memcpy(&v, b, 4); return v; }
        case PlyType::F32: { float v; std::memcpy(&v, b, 4); return v; }
        default: { double v; std::memcpy(&v, b, 8); return v; }
        }
    };

    TriangleMesh m;
    bool have_vertices = false;
    // The faces' indices, flat: face q is face_idx[face_start[q] .. face_start[q + 1]).
    std::vector<long long> face_idx;
    std::vector<size_t> face_start{0}, face_row, face_line;
    const PlyElement* face_elem = nullptr;
    for (const PlyElement& e : elems) {
        const bool is_vertex = e.name == "vertex", is_face = e.name == "face";
        int ix = -1, iy = -1, iz = -1, iidx = -1;
        for (size_t q = 0; q < e.props.size(); ++q) {
            const std::string& n = e.props[q].name;
            if (n == "x") ix = int(q);
            if (n == "y") iy = int(q);
            if (n == "z") iz = int(q);
            if ((n == "vertex_indices" || n == "vertex_index") && e.props[q].list) iidx = int(q);
        }
        if (is_vertex && (ix < 0 || iy < 0 || iz < 0)) throw InputError(file, "header", "element 'vertex' has no x, y and z properties");
        if (is_face && iidx < 0) throw InputError(file, "header", "element 'face' has no list property 'vertex_indices'");
        have_vertices = have_vertices || is_vertex;
        if (is_face) face_elem = &e;
        if (is_vertex) m.vertices.reserve(m.vertices.size() + e.count);  // the count fits the file (check_ply_counts)
        for (size_t r = 0; r < e.count; ++r) {
            Vec3d v;
            const size_t first_index = face_idx.size();
            size_t ti = 0;
            if (ascii) {
                do {
                    if (!lines.next(l)) throw InputError(file, at_line(lines.number), "the file ends early: expected " + std::to_string(e.count) +
                                                                                       " '" + printable(e.name) + "' lines");
                    tokens(l, tk);
                } while (tk.empty());
            }
            auto fail = [&](const std::string& what) { throw InputError(file, where_of(e, r, lines.number), what); };
            auto next_value = [&](PlyType t) -> double {
                if (!ascii) {
                    if (size_t(ply_size(t)) > text.size() - pos) fail("the file ends early (truncated binary PLY data)");
                    return read_binary(t);
                }
                if (ti >= tk.size()) fail("too few values on this '" + printable(e.name) + "' line");
                const bool integral = t != PlyType::F32 && t != PlyType::F64;
                return integral ? double(parse_int(tk[ti++], file, lines.number, "an integer PLY value"))
                                : parse_double(tk[ti++], file, lines.number, "a PLY value");
            };
            // List counts and vertex indices must be whole numbers, whatever type the header gave.
            auto whole = [&](double x, const char* what) {
                if (!std::isfinite(x) || x != std::floor(x) || std::abs(x) > 4e9)
                    fail(std::string(what) + " must be a whole number, got " + std::to_string(x));
                return (long long)x;
            };
            for (size_t q = 0; q < e.props.size(); ++q) {
                const PlyProperty& p = e.props[q];
                if (p.list) {
                    const long long cnt = whole(next_value(p.count_type), "a list length");
                    if (cnt < 0) fail("bad list length " + std::to_string(cnt));
                    // A length the rest of the file cannot hold is refused before its values are read.
                    const size_t left = ascii ? tk.size() - ti : (text.size() - pos) / size_t(ply_size(p.type));
                    if (size_t(cnt) > left)
                        fail(ascii ? "a list of " + std::to_string(cnt) + " values, but only " + std::to_string(left) + " follow on this line"
                                   : "a list of " + std::to_string(cnt) + " values of " + std::to_string(ply_size(p.type)) +
                                         " bytes each, but the file ends after " + std::to_string(text.size() - pos) +
                                         " more bytes (truncated binary PLY data)");
                    for (long long c = 0; c < cnt; ++c) {
                        const double x = next_value(p.type);
                        if (is_face && int(q) == iidx) face_idx.push_back(whole(x, "a vertex index"));
                    }
                } else {
                    const double x = next_value(p.type);
                    if (int(q) == ix) v.x = x;
                    if (int(q) == iy) v.y = x;
                    if (int(q) == iz) v.z = x;
                }
            }
            if (ascii && ti != tk.size())
                fail("too many values on this '" + printable(e.name) + "' line (expected " + std::to_string(ti) + ", got " +
                     std::to_string(tk.size()) + ")");
            if (is_vertex) {
                check_finite(v, file, where_of(e, r, lines.number));
                m.vertices.push_back(v);
            } else if (is_face) {
                const size_t corners = face_idx.size() - first_index;
                if (corners < 3) fail("a face needs at least 3 vertices, got " + std::to_string(corners));
                face_start.push_back(face_idx.size());
                face_row.push_back(r);
                face_line.push_back(lines.number);
            }
        }
    }
    if (!have_vertices) throw InputError(file, "header", "no 'vertex' element");
    if (ascii) {
        while (lines.next(l))
            if (tokens(l, tk); !tk.empty()) throw InputError(file, at_line(lines.number), "unexpected data after the last element");
    } else if (pos != text.size()) {
        throw InputError(file, "", std::to_string(text.size() - pos) + " unexpected bytes after the last element");
    }
    std::vector<uint32_t> poly;
    for (size_t q = 0; q + 1 < face_start.size(); ++q) {
        poly.clear();
        for (size_t c = face_start[q]; c < face_start[q + 1]; ++c) {
            const long long v = face_idx[c];
            if (v < 0 || v >= (long long)m.vertices.size())
                throw InputError(file, where_of(*face_elem, face_row[q], face_line[q]),
                                 "vertex index " + std::to_string(v) + " is out of range (the file has " + std::to_string(m.vertices.size()) +
                                     " vertices, indices from 0)");
            poly.push_back(uint32_t(v));
        }
        add_polygon(m, poly);
    }
    return m;
}

// ---------------------------------------------------------------------------------------- STL
struct Welder {  // STL stores corners per triangle; shared corners are welded by exact position
    TriangleMesh& m;
    std::map<std::array<double, 3>, uint32_t> ids;
    uint32_t id(const Vec3d& v) {
        auto [it, fresh] = ids.try_emplace({v.x, v.y, v.z}, uint32_t(m.vertices.size()));
        if (fresh) m.vertices.push_back(v);
        return it->second;
    }
};

TriangleMesh read_stl(const std::string& file, const std::string& text) {
    TriangleMesh m;
    Welder weld{m, {}};
    if (text.size() >= 84) {
        const auto* b = reinterpret_cast<const unsigned char*>(text.data() + 80);  // little-endian count
        const uint32_t n = uint32_t(b[0]) | uint32_t(b[1]) << 8 | uint32_t(b[2]) << 16 | uint32_t(b[3]) << 24;
        if (text.size() == 84 + size_t(n) * 50) {  // binary
            for (uint32_t t = 0; t < n; ++t) {
                const char* rec = text.data() + 84 + size_t(t) * 50 + 12;  // skip the normal
                std::array<uint32_t, 3> tri{};
                for (int c = 0; c < 3; ++c) {
                    float f[3];
                    std::memcpy(f, rec + 12 * c, 12);
                    const Vec3d v(f[0], f[1], f[2]);
                    check_finite(v, file, "triangle " + std::to_string(t));
                    tri[size_t(c)] = weld.id(v);
                }
                m.triangles.push_back(tri);
            }
            return m;
        }
    }
    if (lower(text.substr(0, 5)) != "solid")
        throw InputError(file, "", "not an STL file: neither binary (size 84 + 50·triangles) nor ascii ('solid ...')");
    Lines lines(text);
    std::string_view l;
    std::vector<uint32_t> corners;
    bool in_loop = false;
    size_t loop_line = 0;
    std::vector<std::string_view> t;
    while (lines.next(l)) {
        tokens(l, t);
        if (t.empty()) continue;
        if (t[0] == "vertex") {
            if (!in_loop) throw InputError(file, at_line(lines.number), "'vertex' outside an 'outer loop'");
            if (t.size() != 4) throw InputError(file, at_line(lines.number), "expected 'vertex x y z'");
            const Vec3d v(parse_double(t[1], file, lines.number, "vertex x"), parse_double(t[2], file, lines.number, "vertex y"),
                          parse_double(t[3], file, lines.number, "vertex z"));
            corners.push_back(weld.id(v));
        } else if (t[0] == "outer") {
            if (in_loop) throw InputError(file, at_line(lines.number), "'outer loop' inside a loop");
            in_loop = true;
            loop_line = lines.number;
        } else if (t[0] == "endloop") {
            if (!in_loop) throw InputError(file, at_line(lines.number), "'endloop' without 'outer loop'");
            if (corners.size() < 3) throw InputError(file, at_line(lines.number), "a facet needs 3 vertices, got " + std::to_string(corners.size()));
            add_polygon(m, corners);
            corners.clear();
            in_loop = false;
        } else if (t[0] != "solid" && t[0] != "facet" && t[0] != "endfacet" && t[0] != "endsolid") {
            throw InputError(file, at_line(lines.number), "unexpected STL line '" + std::string(l) + "'");
        }
    }
    if (in_loop) throw InputError(file, at_line(loop_line), "the file ends inside this facet's loop (truncated)");
    return m;
}

}  // namespace

namespace {
std::string mesh_format(const std::string& path) {
    const std::string ext = lower(std::filesystem::path(path).extension().string());
    if (ext != ".obj" && ext != ".ply" && ext != ".stl")
        throw InputError(path, "", "unknown mesh format '" + ext + "' (expected .obj, .ply or .stl)");
    return ext;
}
TriangleMesh parse_mesh_as(const std::string& ext, const std::string& path, const std::string& text) {
    TriangleMesh m = ext == ".obj" ? read_obj(path, text) : ext == ".ply" ? read_ply(path, text) : read_stl(path, text);
    if (m.triangles.empty()) throw InputError(path, "", "the mesh has no triangles");
    return m;
}
}  // namespace

TriangleMesh read_mesh(const std::string& path) {
    const std::string ext = mesh_format(path);  // before reading: an unknown format is refused unread
    return parse_mesh_as(ext, path, read_input_file(path, "mesh"));
}

TriangleMesh parse_mesh(const std::string& path, const std::string& bytes) { return parse_mesh_as(mesh_format(path), path, bytes); }

std::vector<std::string> mesh_warnings(const std::string& path, const MeshReport& r) {
    std::vector<std::string> w;
    if (r.degenerate_triangles)
        w.push_back(path + ": warning: " + std::to_string(r.degenerate_triangles) + " degenerate (zero-area) triangles");
    if (r.boundary_edges)
        w.push_back(path + ": warning: the mesh is open (" + std::to_string(r.boundary_edges) +
                    " boundary edges); inside and outside come from the winding number");
    if (r.nonmanifold_edges)
        w.push_back(path + ": warning: " + std::to_string(r.nonmanifold_edges) + " non-manifold edges (shared by 3 or more triangles)");
    return w;
}

}  // namespace flipsim::io

#include "io/ply.h"

#include <algorithm>
#include <bit>
#include <cstring>
#include <fstream>
#include <sstream>
#include <vector>

#include "flipsim/core/error.h"
#include "io/input_file.h"
#include "io/output.h"

namespace flipsim::io {

static_assert(std::endian::native == std::endian::little, "PLY writer assumes a little-endian host");

namespace {

/// Records a streamed write or read-back handles at a time (64 Ki: a few MB of buffer).
constexpr size_t kChunk = size_t(1) << 16;

const char* kProps[15] = {"x", "y", "z", "vx", "vy", "vz", "cxx", "cxy", "cxz", "cyx", "cyy", "cyz", "czx", "czy", "czz"};

/// One property of the cache's vertex: its PLY type, name and size in bytes.
struct Prop {
    const char* type;
    const char* name;
    size_t bytes;
};

/// The properties a cache with these channels has, in the order they are written.
std::vector<Prop> cache_layout(bool affine, uint32_t attributes) {
    std::vector<Prop> l;
    for (int c = 0; c < (affine ? 15 : 6); ++c) l.push_back({"float", kProps[c], 4});
    if (attributes & kAttrAge) l.push_back({"float", "age", 4});
    if (attributes & kAttrSource) l.push_back({"int", "source", 4});
    if (attributes & kAttrId) l.push_back({"uint", "id", 4});
    if (attributes & kAttrColor)
        for (const char* c : {"red", "green", "blue"}) l.push_back({"uchar", c, 1});
    return l;
}

}  // namespace

namespace {

/// The header, and the bytes per record, of a cache with these channels.
std::string cache_header(const Particles& p, const std::string& comment, bool affine, uint32_t attributes, size_t& stride) {
    FLIPSIM_CHECK(!affine || p.affine_enabled(), "the particle cache's affine properties need APIC particles");
    FLIPSIM_CHECK((p.attributes() & attributes) == attributes, "the particle cache's attributes must be the particles'");
    std::ostringstream h;
    h << "ply\nformat binary_little_endian 1.0\n";
    if (!comment.empty()) h << "comment " << comment << "\n";
    h << "element vertex " << p.size() << "\n";
    stride = 0;
    for (const Prop& q : cache_layout(affine, attributes)) {
        h << "property " << q.type << " " << q.name << "\n";
        stride += q.bytes;
    }
    h << "end_header\n";
    return h.str();
}

/// Records [first, first + count) into dst (count · stride bytes).
void encode_records(const Particles& p, bool affine, uint32_t attributes, size_t first, size_t count, char* dst) {
    const int floats = affine ? 15 : 6;
    const float* ch[15];
    for (int c = 0; c < floats; ++c) ch[c] = p.channel(c).data();
    for (size_t i = first; i < first + count; ++i) {
        for (int c = 0; c < floats; ++c, dst += 4) std::memcpy(dst, &ch[c][i], 4);
        if (attributes & kAttrAge) std::memcpy(dst, &p.age[i], 4), dst += 4;
        if (attributes & kAttrSource) std::memcpy(dst, &p.source[i], 4), dst += 4;
        if (attributes & kAttrId) std::memcpy(dst, &p.id[i], 4), dst += 4;
        if (attributes & kAttrColor)
            for (int c = 0; c < 3; ++c) *dst++ = char(color_byte(p.color[c][i]));
    }
}

}  // namespace

std::string encode_particles_ply(const Particles& p, const std::string& comment, bool affine, uint32_t attributes) {
    size_t stride = 0;
    std::string out = cache_header(p, comment, affine, attributes, stride);
    const size_t head = out.size();
    out.resize(head + p.size() * stride);
    encode_records(p, affine, attributes, 0, p.size(), out.data() + head);
    return out;
}

void write_particles_ply(const std::string& path, const Particles& p, const std::string& comment, bool affine, uint32_t attributes) {
    size_t stride = 0;
    const std::string header = cache_header(p, comment, affine, attributes, stride);
    AtomicFile f(path);
    f.write(header.data(), header.size());
    // 64 Ki particles at a time: a 1.5–4 MB buffer however large the frame.
    std::vector<char> buf(std::min(p.size(), kChunk) * stride);
    for (size_t first = 0; first < p.size(); first += kChunk) {
        const size_t count = std::min(kChunk, p.size() - first);
        encode_records(p, affine, attributes, first, count, buf.data());
        f.write(buf.data(), count * stride);
    }
    f.commit();
}

Particles read_particles_ply(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(path, "", cannot_open("PLY file"));
    return read_particles_ply(in, path);
}

namespace {

/// What a particle cache's header says: its count, channels and bytes per record, checked
/// against the writer's layout (cache_layout) and against what the file holds; the stream is
/// left at the first record.
struct CacheHeader {
    size_t count = 0, stride = 0;
    bool affine = false;
    uint32_t attributes = 0;
};

CacheHeader read_cache_header(std::istream& in, const std::string& path) {
    std::string line;
    size_t count = 0;
    int lineno = 0;
    bool binary = false, have_element = false;
    std::vector<std::pair<std::string, std::string>> props;  // (type, name) in order
    std::vector<int> prop_lines;
    while (std::getline(in, line)) {
        ++lineno;
        if (line == "end_header") break;
        std::istringstream ls(line);
        std::string w;
        ls >> w;
        if (w == "format") {
            std::string f;
            ls >> f;
            binary = f == "binary_little_endian";
        } else if (w == "element") {
            std::string e;
            ls >> e;
            if (e != "vertex") throw InputError(path, std::to_string(lineno), "unexpected element '" + e + "'");
            if (have_element) throw InputError(path, std::to_string(lineno), "a second 'element vertex' line");
            if (!(ls >> count)) throw InputError(path, std::to_string(lineno), "expected a vertex count after 'element vertex'");
            have_element = true;
        } else if (w == "property") {
            std::string t, n;
            ls >> t >> n;
            props.emplace_back(t, n);
            prop_lines.push_back(lineno);
        }
    }
    // The layout: the 6 or 15 floats, then the attributes present, each in the writer's order
    // and type (cache_layout); anything else names its line.
    const bool affine = props.size() >= 7 && props[6].second == "cxx";
    uint32_t attributes = 0;
    {
        size_t q = affine ? 15 : 6;
        for (const auto& [bit, name] : {std::pair{kAttrAge, "age"}, std::pair{kAttrSource, "source"}, std::pair{kAttrId, "id"},
                                        std::pair{kAttrColor, "red"}})
            if (q < props.size() && props[q].second == name) {
                attributes |= bit;
                q += bit == kAttrColor ? 3 : 1;
            }
    }
    const std::vector<Prop> layout = cache_layout(affine, attributes);
    for (size_t q = 0; q < std::max(layout.size(), props.size()); ++q) {
        if (q < layout.size() && q < props.size() && props[q].first == layout[q].type && props[q].second == layout[q].name) continue;
        const std::string where = q < prop_lines.size() ? std::to_string(prop_lines[q]) : "";
        if (q >= layout.size())
            throw InputError(path, where, "unexpected property '" + props[q].second + "' (a flipsim particle cache has x y z vx vy vz, "
                                          "optionally cxx ... czz, then age, source, id, red green blue)");
        throw InputError(path, where, std::string("expected 'property ") + layout[q].type + " " + layout[q].name + "'");
    }
    if (!binary || props.size() < 6) throw InputError(path, "", "not a flipsim binary particle PLY");
    size_t stride = 0;
    for (const Prop& q : layout) stride += q.bytes;
    // The count must fit in what the file holds, so a corrupt header cannot ask for terabytes.
    const std::streampos body = in.tellg();
    in.seekg(0, std::ios::end);
    const std::streamoff left = in.tellg() - body;
    in.seekg(body);
    if (left < 0 || count > size_t(left) / stride)
        throw InputError(path, "", "file ends after " + std::to_string(left < 0 ? 0 : size_t(left) / stride) + " of " +
                                       std::to_string(count) + " vertices");
    return {count, stride, affine, attributes};
}

}  // namespace

Particles read_particles_ply(std::istream& in, const std::string& path) {
    const CacheHeader h = read_cache_header(in, path);
    const size_t count = h.count, stride = h.stride;
    const bool affine = h.affine;
    const uint32_t attributes = h.attributes;
    Particles p;
    p.set_affine(affine);
    p.set_attributes(attributes);
    p.resize(count);
    const int floats = affine ? 15 : 6;
    std::vector<char> row(stride);
    for (size_t i = 0; i < count; ++i) {
        if (!in.read(row.data(), std::streamsize(stride)))
            throw InputError(path, "", "file ends after " + std::to_string(i) + " of " + std::to_string(count) + " vertices");
        const char* src = row.data();
        for (int c = 0; c < floats; ++c, src += 4) std::memcpy(&p.channel(c)[i], src, 4);
        if (attributes & kAttrAge) std::memcpy(&p.age[i], src, 4), src += 4;
        if (attributes & kAttrSource) std::memcpy(&p.source[i], src, 4), src += 4;
        if (attributes & kAttrId) std::memcpy(&p.id[i], src, 4), src += 4;
        if (attributes & kAttrColor)
            for (int c = 0; c < 3; ++c) p.color[c][i] = color_of_byte(uint8_t(*src++));
    }
    return p;
}

void read_particle_velocities(const std::string& path, Particles& p) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(path, "", cannot_open("PLY file"));
    const CacheHeader h = read_cache_header(in, path);
    if (h.count != p.size())
        throw InputError(path, "", "holds " + std::to_string(h.count) + " particles, not the frame's " + std::to_string(p.size()) +
                                       ": changed during the run");
    for (std::vector<float>* v : {&p.vx, &p.vy, &p.vz}) v->resize(h.count);
    // vx vy vz are the 4th to 6th floats of each record (cache_layout), read kChunk records at a time.
    std::vector<char> buf(std::min(h.count, kChunk) * h.stride);
    for (size_t first = 0; first < h.count; first += kChunk) {
        const size_t n = std::min(kChunk, h.count - first);
        if (!in.read(buf.data(), std::streamsize(n * h.stride)))
            throw InputError(path, "", "file ends within its first " + std::to_string(first + n) + " of " + std::to_string(h.count) +
                                           " vertices");
        for (size_t i = 0; i < n; ++i) {
            const char* src = buf.data() + i * h.stride + 12;
            std::memcpy(&p.vx[first + i], src, 4);
            std::memcpy(&p.vy[first + i], src + 4, 4);
            std::memcpy(&p.vz[first + i], src + 8, 4);
        }
    }
}

}  // namespace flipsim::io

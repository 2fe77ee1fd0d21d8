#include "io/ply.h"

#include <bit>
#include <cstring>
#include <fstream>
#include <sstream>

#include "flipsim/core/error.h"

namespace flipsim::io {

static_assert(std::endian::native == std::endian::little, "PLY writer assumes a little-endian host");

static const char* kProps[6] = {"x", "y", "z", "vx", "vy", "vz"};

std::string encode_particles_ply(const Particles& p, const std::string& comment) {
    std::ostringstream h;
    h << "ply\nformat binary_little_endian 1.0\n";
    if (!comment.empty()) h << "comment " << comment << "\n";
    h << "element vertex " << p.size() << "\n";
    for (const char* name : kProps) h << "property float " << name << "\n";
    h << "end_header\n";
    std::string out = h.str();
    const size_t head = out.size();
    out.resize(head + p.size() * 6 * sizeof(float));
    char* dst = out.data() + head;
    for (size_t i = 0; i < p.size(); ++i) {
        const float v[6] = {p.x[i], p.y[i], p.z[i], p.vx[i], p.vy[i], p.vz[i]};
        std::memcpy(dst + i * sizeof(v), v, sizeof(v));
    }
    return out;
}

Particles read_particles_ply(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(path, "", "cannot open PLY file");
    std::string line;
    size_t count = 0;
    int props = 0, lineno = 0;
    bool binary = false, have_element = false;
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
            if (t != "float" || props >= 6 || n != kProps[props])
                throw InputError(path, std::to_string(lineno), "expected 'property float " +
                                 std::string(props < 6 ? kProps[props] : "?") + "'");
            ++props;
        }
    }
    if (!binary || props != 6) throw InputError(path, "", "not a flipsim binary particle PLY");
    // The count must fit in what the file holds, so a corrupt header cannot ask for terabytes.
    const std::streampos body = in.tellg();
    in.seekg(0, std::ios::end);
    const std::streamoff left = in.tellg() - body;
    in.seekg(body);
    constexpr size_t kVertexBytes = 6 * sizeof(float);
    if (left < 0 || count > size_t(left) / kVertexBytes)
        throw InputError(path, "", "file ends after " + std::to_string(left < 0 ? 0 : size_t(left) / kVertexBytes) +
                                   " of " + std::to_string(count) + " vertices");
    Particles p;
    p.reserve(count);
    for (size_t i = 0; i < count; ++i) {
        float v[6];
        if (!in.read(reinterpret_cast<char*>(v), sizeof(v)))
            throw InputError(path, "", "file ends after " + std::to_string(i) + " of " + std::to_string(count) + " vertices");
        for (int c = 0; c < 6; ++c) p.channel(c).push_back(v[c]);
    }
    return p;
}

}  // namespace flipsim::io

#include "io/ply.h"

#include <bit>
#include <cstring>
#include <fstream>
#include <sstream>

#include "flipsim/core/error.h"

namespace flipsim::io {

static_assert(std::endian::native == std::endian::little, "PLY writer assumes a little-endian host");

static const char* kProps[15] = {"x", "y", "z", "vx", "vy", "vz", "cxx", "cxy", "cxz",
                                 "cyx", "cyy", "cyz", "czx", "czy", "czz"};

std::string encode_particles_ply(const Particles& p, const std::string& comment, bool affine) {
    FLIPSIM_CHECK(!affine || p.affine_enabled(), "the particle cache's affine properties need APIC particles");
    const int props = affine ? 15 : 6;
    std::ostringstream h;
    h << "ply\nformat binary_little_endian 1.0\n";
    if (!comment.empty()) h << "comment " << comment << "\n";
    h << "element vertex " << p.size() << "\n";
    for (int c = 0; c < props; ++c) h << "property float " << kProps[c] << "\n";
    h << "end_header\n";
    std::string out = h.str();
    const size_t head = out.size();
    out.resize(head + p.size() * size_t(props) * sizeof(float));
    char* dst = out.data() + head;
    const float* ch[15];
    for (int c = 0; c < props; ++c) ch[c] = p.channel(c).data();
    for (size_t i = 0; i < p.size(); ++i) {
        float v[15];
        for (int c = 0; c < props; ++c) v[c] = ch[c][i];
        std::memcpy(dst + i * size_t(props) * sizeof(float), v, size_t(props) * sizeof(float));
    }
    return out;
}

Particles read_particles_ply(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(path, "", "cannot open PLY file");
    return read_particles_ply(in, path);
}

Particles read_particles_ply(std::istream& in, const std::string& path) {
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
            if (t != "float" || props >= 15 || n != kProps[props])
                throw InputError(path, std::to_string(lineno), "expected 'property float " +
                                 std::string(props < 15 ? kProps[props] : "?") + "'");
            ++props;
        }
    }
    if (!binary || (props != 6 && props != 15)) throw InputError(path, "", "not a flipsim binary particle PLY");
    // The count must fit in what the file holds, so a corrupt header cannot ask for terabytes.
    const std::streampos body = in.tellg();
    in.seekg(0, std::ios::end);
    const std::streamoff left = in.tellg() - body;
    in.seekg(body);
    const size_t kVertexBytes = size_t(props) * sizeof(float);
    if (left < 0 || count > size_t(left) / kVertexBytes)
        throw InputError(path, "", "file ends after " + std::to_string(left < 0 ? 0 : size_t(left) / kVertexBytes) +
                                   " of " + std::to_string(count) + " vertices");
    Particles p;
    p.set_affine(props == 15);
    p.reserve(count);
    for (size_t i = 0; i < count; ++i) {
        float v[15];
        if (!in.read(reinterpret_cast<char*>(v), std::streamsize(kVertexBytes)))
            throw InputError(path, "", "file ends after " + std::to_string(i) + " of " + std::to_string(count) + " vertices");
        for (int c = 0; c < props; ++c) p.channel(c).push_back(v[c]);
    }
    return p;
}

}  // namespace flipsim::io

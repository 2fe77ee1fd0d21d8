#include "io/vtk.h"

#include <bit>
#include <cstdio>
#include <cstring>
#include <sstream>

namespace flipsim::io {

static_assert(std::endian::native == std::endian::little, "the VTK writer assumes a little-endian host");

namespace {

/// A .vtp file's XML and its appended data, built array by array: each array's bytes go into
/// the appended block after an 8-byte length, and its DataArray tag records their offset.
class VtpWriter {
  public:
    template <class T>
    std::string array(const char* type, const char* name, int components, const T* data, size_t count) {
        char tag[256];
        std::snprintf(tag, sizeof tag,
                      "<DataArray type=\"%s\" Name=\"%s\" NumberOfComponents=\"%d\" format=\"appended\" offset=\"%zu\"/>\n", type,
                      name, components, appended_.size());
        const uint64_t bytes = uint64_t(count) * sizeof(T);
        appended_.append(reinterpret_cast<const char*>(&bytes), 8);
        if (bytes) appended_.append(reinterpret_cast<const char*>(data), size_t(bytes));
        return tag;
    }
    std::string file(const std::string& piece) const {
        std::string out = "<?xml version=\"1.0\"?>\n"
                          "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n"
                          "<PolyData>\n" +
                          piece + "</PolyData>\n<AppendedData encoding=\"raw\">\n_";
        out += appended_;
        out += "\n</AppendedData>\n</VTKFile>\n";
        return out;
    }

  private:
    std::string appended_;
};

}  // namespace

std::string encode_particles_vtp(const Particles& p, uint32_t attributes) {
    const size_t n = p.size();
    VtpWriter w;
    std::vector<float> xyz(3 * n), vel(3 * n);
    for (size_t i = 0; i < n; ++i) {
        xyz[3 * i] = p.x[i], xyz[3 * i + 1] = p.y[i], xyz[3 * i + 2] = p.z[i];
        vel[3 * i] = p.vx[i], vel[3 * i + 1] = p.vy[i], vel[3 * i + 2] = p.vz[i];
    }
    // One vertex cell per particle, so ParaView draws them.
    std::vector<int64_t> conn(n), offs(n);
    for (size_t i = 0; i < n; ++i) conn[i] = int64_t(i), offs[i] = int64_t(i + 1);
    std::ostringstream s;
    s << "<Piece NumberOfPoints=\"" << n << "\" NumberOfVerts=\"" << n << "\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">\n";
    s << "<PointData Vectors=\"velocity\">\n" << w.array("Float32", "velocity", 3, vel.data(), vel.size());
    if (attributes & kAttrAge) s << w.array("Float32", "age", 1, p.age.data(), n);
    if (attributes & kAttrSource) s << w.array("Int32", "source", 1, reinterpret_cast<const int32_t*>(p.source.data()), n);
    if (attributes & kAttrId) s << w.array("UInt32", "id", 1, p.id.data(), n);
    if (attributes & kAttrColor) {
        std::vector<uint8_t> rgb(3 * n);
        for (size_t i = 0; i < n; ++i)
            for (int c = 0; c < 3; ++c) rgb[3 * i + size_t(c)] = color_byte(p.color[c][i]);
        s << w.array("UInt8", "color", 3, rgb.data(), rgb.size());
    }
    s << "</PointData>\n<Points>\n" << w.array("Float32", "Points", 3, xyz.data(), xyz.size()) << "</Points>\n";
    s << "<Verts>\n" << w.array("Int64", "connectivity", 1, conn.data(), n) << w.array("Int64", "offsets", 1, offs.data(), n)
      << "</Verts>\n</Piece>\n";
    return w.file(s.str());
}

std::string encode_mesh_vtp(const std::vector<std::array<float, 3>>& positions, const std::vector<std::array<float, 3>>& normals,
                            const std::vector<std::array<uint32_t, 3>>& triangles,
                            const std::vector<std::array<uint8_t, 3>>& colors,
                            const std::vector<std::array<float, 3>>& velocities) {
    VtpWriter w;
    const size_t nv = positions.size(), nt = triangles.size();
    std::vector<int64_t> conn(3 * nt), offs(nt);
    for (size_t t = 0; t < nt; ++t) {
        for (int c = 0; c < 3; ++c) conn[3 * t + size_t(c)] = int64_t(triangles[t][size_t(c)]);
        offs[t] = int64_t(3 * (t + 1));
    }
    std::ostringstream s;
    s << "<Piece NumberOfPoints=\"" << nv << "\" NumberOfVerts=\"0\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"" << nt
      << "\">\n";
    s << "<PointData Normals=\"Normals\">\n" << w.array("Float32", "Normals", 3, normals.data()->data(), 3 * normals.size());
    if (!colors.empty()) s << w.array("UInt8", "color", 3, colors.data()->data(), 3 * colors.size());
    if (!velocities.empty()) s << w.array("Float32", "velocity", 3, velocities.data()->data(), 3 * velocities.size());
    s << "</PointData>\n<Points>\n" << w.array("Float32", "Points", 3, positions.data()->data(), 3 * nv) << "</Points>\n";
    s << "<Polys>\n" << w.array("Int64", "connectivity", 1, conn.data(), conn.size())
      << w.array("Int64", "offsets", 1, offs.data(), offs.size()) << "</Polys>\n</Piece>\n";
    return w.file(s.str());
}

std::string encode_pvd(const std::string& prefix, int last, double fps) {
    std::ostringstream s;
    s.precision(17);
    s << "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n<Collection>\n";
    for (int k = 0; k <= last; ++k) {
        char name[64];
        std::snprintf(name, sizeof name, "%s_%04d.vtp", prefix.c_str(), k);
        s << "<DataSet timestep=\"" << double(k) / fps << "\" group=\"\" part=\"0\" file=\"" << name << "\"/>\n";
    }
    s << "</Collection>\n</VTKFile>\n";
    return s.str();
}

std::string vtk_frame_name(const std::string& prefix, int frame) {
    char name[64];
    std::snprintf(name, sizeof name, "vtk/%s_%04d.vtp", prefix.c_str(), frame);
    return name;
}

}  // namespace flipsim::io

/// @file surface/vdb_files.h
/// What the OpenVDB files of src/surface share: the library's one-time set-up, the transform
/// that puts voxel (i, j, k) at simulation cell (i, j, k)'s centre, and the atomic write with
/// flipsim's metadata. Included by surface.cpp and particle_vdb.cpp only (OpenVDB's headers
/// stay out of the rest, docs/architecture.md).
#pragma once
#include <filesystem>
#include <mutex>
#include <string>

#include <openvdb/openvdb.h>

#include "flipsim/core/error.h"
#include "flipsim/grid/grid_spec.h"
#include "io/output.h"

namespace flipsim::surface {

inline void init_vdb() {
    static std::once_flag once;
    std::call_once(once, [] { openvdb::initialize(); });
}

/// Index space of a cell-centred grid: voxel (i, j, k) has its centre at origin + (i + ½)·dx.
inline openvdb::math::Transform::Ptr cell_centred_transform(const GridSpec& g) {
    auto t = openvdb::math::Transform::createLinearTransform(g.dx);
    t->postTranslate(openvdb::Vec3d(g.origin.x + 0.5 * g.dx, g.origin.y + 0.5 * g.dx, g.origin.z + 0.5 * g.dx));
    return t;
}

/// Writes `grids` to `path` via path.tmp and a rename, with the file metadata creator
/// ("flipsim"), frame and time, in OpenVDB's `compression` (io::COMPRESS_* flags). Throws
/// WriteError naming the file.
inline void write_vdb_file(const std::string& path, const openvdb::GridPtrVec& grids, int frame, double time, uint32_t compression) {
    openvdb::MetaMap meta;
    meta.insertMeta("creator", openvdb::StringMetadata("flipsim"));
    meta.insertMeta("frame", openvdb::Int32Metadata(frame));
    meta.insertMeta("time", openvdb::DoubleMetadata(time));
    const std::string tmp = path + ".tmp";
    try {
        openvdb::io::File file(tmp);
        file.setCompression(compression);
        file.write(grids, meta);
        file.close();
    } catch (const std::exception& e) {
        std::error_code ec;
        std::filesystem::remove(tmp, ec);
        throw WriteError("cannot write '" + path + "': " + e.what());
    }
    io::rename_into_place(tmp, path);
}

}  // namespace flipsim::surface

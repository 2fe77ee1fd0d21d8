#include "surface/particle_vdb.h"
#include "surface/vdb_files.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include <openvdb/openvdb.h>
#include <openvdb/points/PointAttribute.h>
#include <openvdb/points/PointDataGrid.h>
#include <tbb/parallel_sort.h>

#include "flipsim/core/error.h"
#include "flipsim/core/parallel.h"
#include "io/output.h"
#include "io/ply.h"

namespace flipsim::surface {

namespace {

namespace vdb = openvdb;
namespace pts = openvdb::points;
using Leaf = pts::PointDataTree::LeafNodeType;
using PositionArray = pts::TypedAttributeArray<vdb::Vec3f, pts::FixedPointCodec<false, pts::PositionRange>>;
constexpr const char* kGridName = "particles";

/// A particle's place in the grid: its leaf (packed), its voxel's offset in the leaf, its index.
/// Sorted, each leaf's points come voxel by voxel, in the same order on any thread count.
struct Slot {
    uint64_t key;  ///< leaf << 9 | voxel offset
    uint32_t index;
    bool operator<(const Slot& o) const { return key < o.key || (key == o.key && index < o.index); }
};

/// The particles a grid holds, leaf by leaf in the tree's order and voxel by voxel.
Particles decode(const pts::PointDataGrid& grid, const std::string& path) {
    std::vector<const Leaf*> leaves;
    std::vector<size_t> start{0};
    for (auto it = grid.tree().cbeginLeaf(); it; ++it) {
        leaves.push_back(&*it);
        start.push_back(start.back() + size_t(it->pointCount()));
    }
    Particles p;
    if (leaves.empty()) return p;
    const pts::AttributeSet::Descriptor& d = leaves[0]->attributeSet().descriptor();
    auto at = [&](const char* name) { return d.find(name); };
    const size_t none = pts::AttributeSet::INVALID_POS;
    if (at("P") == none || at("v") == none)
        throw InputError(path, "", "the points grid 'particles' has no 'P' or no 'v' attribute: not a flipsim particle cache");
    p.set_affine(at("affine") != none);
    p.set_attributes((at("age") != none ? kAttrAge : 0u) | (at("source") != none ? kAttrSource : 0u) | (at("id") != none ? kAttrId : 0u) |
                     (at("Cd") != none ? kAttrColor : 0u));
    p.resize(start.back());
    const vdb::math::Transform& xf = grid.transform();
    try {
        parallel_for_each(leaves.size(), [&](size_t l) {
            const Leaf& leaf = *leaves[l];
            pts::AttributeHandle<vdb::Vec3f> pos(leaf.constAttributeArray(at("P"))), vel(leaf.constAttributeArray(at("v")));
            std::unique_ptr<pts::AttributeHandle<vdb::math::Mat3<float>>> aff;
            std::unique_ptr<pts::AttributeHandle<float>> age;
            std::unique_ptr<pts::AttributeHandle<int32_t>> src;
            std::unique_ptr<pts::AttributeHandle<int64_t>> id;
            std::unique_ptr<pts::AttributeHandle<vdb::Vec3f>> cd;
            if (p.affine_enabled()) aff = std::make_unique<pts::AttributeHandle<vdb::math::Mat3<float>>>(leaf.constAttributeArray(at("affine")));
            if (p.has(kAttrAge)) age = std::make_unique<pts::AttributeHandle<float>>(leaf.constAttributeArray(at("age")));
            if (p.has(kAttrSource)) src = std::make_unique<pts::AttributeHandle<int32_t>>(leaf.constAttributeArray(at("source")));
            if (p.has(kAttrId)) id = std::make_unique<pts::AttributeHandle<int64_t>>(leaf.constAttributeArray(at("id")));
            if (p.has(kAttrColor)) cd = std::make_unique<pts::AttributeHandle<vdb::Vec3f>>(leaf.constAttributeArray(at("Cd")));
            for (auto idx = leaf.beginIndexOn(); idx; ++idx) {
                const vdb::Index n = *idx;
                const size_t i = start[l] + n;
                const vdb::Vec3d w = xf.indexToWorld(idx.getCoord().asVec3d() + vdb::Vec3d(pos.get(n)));
                p.x[i] = float(w.x()), p.y[i] = float(w.y()), p.z[i] = float(w.z());
                const vdb::Vec3f v = vel.get(n);
                p.vx[i] = v.x(), p.vy[i] = v.y(), p.vz[i] = v.z();
                if (aff) {
                    const vdb::math::Mat3<float> m = aff->get(n);
                    for (int a = 0; a < 3; ++a)
                        for (int e = 0; e < 3; ++e) p.affine[3 * a + e][i] = m(a, e);
                }
                if (age) p.age[i] = age->get(n);
                if (src) p.source[i] = uint32_t(src->get(n));
                if (id) p.id[i] = uint32_t(id->get(n));
                if (cd)
                    for (int c = 0; c < 3; ++c) p.color[c][i] = cd->get(n)[c];
            }
        }, 16);
    } catch (const vdb::Exception& e) {  // an attribute of another type
        throw InputError(path, "", std::string("the points grid 'particles' is not a flipsim particle cache: ") + e.what());
    }
    return p;
}

/// The points grid of the particles, built leaf by leaf (see Slot).
pts::PointDataGrid::Ptr encode(const Particles& p, const GridSpec& g, bool half_velocity, bool affine, uint32_t attributes) {
    const size_t n = p.size();
    // Leaves are 8³ voxels; the domain's cells (and one beyond each side, for float round-off
    // at the walls) fit in kLeafSpan leaves a side after a shift by one leaf.
    const int span[3] = {(g.n.x >> 3) + 3, (g.n.y >> 3) + 3, (g.n.z >> 3) + 3};
    std::vector<Slot> slots(n);
    std::vector<vdb::Vec3f> offset(n);  // voxel-space position within its voxel, in [-½, ½]
    parallel_for_each(n, [&](size_t i) {
        const double q[3] = {(double(p.x[i]) - g.origin.x) / g.dx - 0.5, (double(p.y[i]) - g.origin.y) / g.dx - 0.5,
                             (double(p.z[i]) - g.origin.z) / g.dx - 0.5};
        int c[3];
        uint64_t leaf = 0;
        for (int a = 0; a < 3; ++a) {
            c[a] = std::clamp(int(std::floor(q[a] + 0.5)), -8, 8 * (span[a] - 1) - 9);
            // Half a step up: the codec truncates to 16 bits, so it rounds (error ≤ dx / 2¹⁷).
            offset[i][a] = float(std::clamp(q[a] - c[a] + 0.5 / 65535.0, -0.5, 0.5));
            leaf = leaf * uint64_t(span[a]) + uint64_t((c[a] >> 3) + 1);
        }
        const uint64_t voxel = uint64_t(((c[0] & 7) << 6) | ((c[1] & 7) << 3) | (c[2] & 7));
        slots[i] = {leaf << 9 | voxel, uint32_t(i)};
    });
    tbb::parallel_sort(slots.begin(), slots.end());

    auto tree = std::make_shared<pts::PointDataTree>();
    std::vector<Leaf*> leaves;
    std::vector<size_t> first;
    for (size_t s = 0; s < n; ++s) {
        if (s > 0 && (slots[s].key >> 9) == (slots[s - 1].key >> 9)) continue;
        uint64_t key = slots[s].key >> 9;
        int c[3];
        for (int a = 2; a >= 0; --a) {
            c[a] = (int(key % uint64_t(span[a])) - 1) * 8;
            key /= uint64_t(span[a]);
        }
        leaves.push_back(tree->touchLeaf(vdb::Coord(c[0], c[1], c[2])));
        first.push_back(s);
    }
    first.push_back(n);

    // The positions first (a leaf's attribute set starts with P alone), then the other
    // attributes appended to every leaf, then their values.
    const auto desc = pts::AttributeSet::Descriptor::create(PositionArray::attributeType());
    {
    // The registry's lock, taken once for every leaf (appendAttribute takes it itself).
    const pts::AttributeArray::ScopedRegistryLock lock;
    parallel_for_each(leaves.size(), [&](size_t l) {
        Leaf& leaf = *leaves[l];
        const size_t s0 = first[l], count = first[l + 1] - s0;
        leaf.initializeAttributes(desc, vdb::Index(count), &lock);
        std::vector<Leaf::ValueType> ends(Leaf::SIZE, Leaf::ValueType(0));
        for (size_t s = s0; s < s0 + count; ++s) ends[slots[s].key & 511] = Leaf::ValueType(vdb::Index32(s - s0 + 1));
        for (size_t o = 1; o < Leaf::SIZE; ++o) ends[o] = std::max(ends[o], ends[o - 1]);
        leaf.setOffsets(ends);
        pts::AttributeWriteHandle<vdb::Vec3f> pos(leaf.attributeArray("P"));
        for (size_t s = s0; s < s0 + count; ++s) pos.set(vdb::Index(s - s0), offset[slots[s].index]);
    }, 4);
    }
    if (half_velocity) pts::appendAttribute<vdb::Vec3f, pts::TruncateCodec>(*tree, "v");
    else pts::appendAttribute<vdb::Vec3f>(*tree, "v");
    if (affine) pts::appendAttribute<vdb::math::Mat3<float>>(*tree, "affine");
    if (attributes & kAttrAge) pts::appendAttribute<float>(*tree, "age");
    if (attributes & kAttrSource) pts::appendAttribute<int32_t>(*tree, "source");
    if (attributes & kAttrId) pts::appendAttribute<int64_t>(*tree, "id");
    if (attributes & kAttrColor) pts::appendAttribute<vdb::Vec3f>(*tree, "Cd");
    parallel_for_each(leaves.size(), [&](size_t l) {
        Leaf& leaf = *leaves[l];
        const size_t s0 = first[l], count = first[l + 1] - s0;
        pts::AttributeWriteHandle<vdb::Vec3f> vel(leaf.attributeArray("v"));
        for (size_t s = s0; s < s0 + count; ++s) {
            const uint32_t i = slots[s].index;
            vel.set(vdb::Index(s - s0), vdb::Vec3f(p.vx[i], p.vy[i], p.vz[i]));
        }
        if (affine) {
            pts::AttributeWriteHandle<vdb::math::Mat3<float>> h(leaf.attributeArray("affine"));
            for (size_t s = s0; s < s0 + count; ++s) {
                const uint32_t i = slots[s].index;
                vdb::math::Mat3<float> m;
                for (int a = 0; a < 3; ++a)
                    for (int e = 0; e < 3; ++e) m(a, e) = p.affine[3 * a + e][i];
                h.set(vdb::Index(s - s0), m);
            }
        }
        if (attributes & kAttrAge) {
            pts::AttributeWriteHandle<float> h(leaf.attributeArray("age"));
            for (size_t s = s0; s < s0 + count; ++s) h.set(vdb::Index(s - s0), p.age[slots[s].index]);
        }
        if (attributes & kAttrSource) {
            pts::AttributeWriteHandle<int32_t> h(leaf.attributeArray("source"));
            for (size_t s = s0; s < s0 + count; ++s) h.set(vdb::Index(s - s0), int32_t(p.source[slots[s].index]));
        }
        if (attributes & kAttrId) {
            pts::AttributeWriteHandle<int64_t> h(leaf.attributeArray("id"));
            for (size_t s = s0; s < s0 + count; ++s) h.set(vdb::Index(s - s0), int64_t(p.id[slots[s].index]));
        }
        if (attributes & kAttrColor) {
            pts::AttributeWriteHandle<vdb::Vec3f> h(leaf.attributeArray("Cd"));
            for (size_t s = s0; s < s0 + count; ++s) {
                const uint32_t i = slots[s].index;
                h.set(vdb::Index(s - s0), vdb::Vec3f(p.color[0][i], p.color[1][i], p.color[2][i]));
            }
        }
    }, 4);
    auto grid = pts::PointDataGrid::create(tree);
    grid->setName(kGridName);
    grid->setTransform(cell_centred_transform(g));
    // The count, where tools listing the file's metadata (vdb_print -l) show it.
    grid->insertMeta("point_count", vdb::Int64Metadata(int64_t(n)));
    return grid;
}

}  // namespace

Particles write_particles_vdb(const std::string& path, const Particles& p, const GridSpec& grid, bool half_velocity, bool affine,
                              uint32_t attributes, int frame, double time) {
    FLIPSIM_CHECK(!affine || p.affine_enabled(), "the particle cache's affine channels need APIC particles");
    FLIPSIM_CHECK((p.attributes() & attributes) == attributes, "the particle cache's attributes must be the particles'");
    init_vdb();
    const pts::PointDataGrid::Ptr g = encode(p, grid, half_velocity, affine, attributes);
    write_vdb_file(path, vdb::GridPtrVec{g}, frame, time,
                   (vdb::io::Archive::hasBloscCompression() ? vdb::io::COMPRESS_BLOSC : vdb::io::COMPRESS_ZIP) |
                       vdb::io::COMPRESS_ACTIVE_MASK);
    Particles back = decode(*g, path);
    if (back.empty()) {  // no leaves to say which channels the file has: the ones asked for
        back.set_affine(affine);
        back.set_attributes(attributes);
    }
    return back;
}

Particles read_particles_vdb(const std::string& path) {
    init_vdb();
    vdb::GridBase::Ptr base;
    try {
        vdb::io::File file(path);
        file.open();
        if (!file.hasGrid(kGridName)) throw InputError(path, "", "has no grid 'particles': not a flipsim particle cache");
        base = file.readGrid(kGridName);
        file.close();
    } catch (const vdb::Exception& e) {
        throw InputError(path, "", std::string("cannot read it as OpenVDB: ") + e.what());
    }
    const auto grid = vdb::gridPtrCast<pts::PointDataGrid>(base);
    if (!grid) throw InputError(path, "", "its grid 'particles' is not a points grid (" + base->type() + ")");
    return decode(*grid, path);
}

Particles read_particle_frame(const std::string& out_dir, int frame, ParticleFormat format) {
    const std::string path = (std::filesystem::path(out_dir) / io::particle_frame_name(frame, format)).string();
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) throw InputError(path, "", "missing particle frame");
    return format == ParticleFormat::Vdb ? read_particles_vdb(path) : io::read_particles_ply(path);
}

}  // namespace flipsim::surface

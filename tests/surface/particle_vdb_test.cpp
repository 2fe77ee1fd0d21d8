// Particle caches as OpenVDB Points (output.particle_format "vdb"): read back through OpenVDB's
// own API within the quantization bound, listed by vdb_print, the same bytes at any thread
// count, and `flipsim mesh` rebuilding a run's surfaces from them byte for byte.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>

#include <openvdb/openvdb.h>
#include <openvdb/points/PointDataGrid.h>

#include "../test_util.h"
#include "flipsim/core/parallel.h"
#include "surface/particle_vdb.h"

namespace fs = std::filesystem;
using namespace flipsim;

namespace {

/// Particles of every kind the cache carries, spread over a box of n³ cells of size dx, off
/// the cell centres (positions of all magnitudes within their voxel), velocities of every size.
Particles random_particles(size_t count, const GridSpec& g, uint64_t seed) {
    Particles p;
    p.set_affine(true);
    p.set_attributes(kAttrAge | kAttrId | kAttrSource | kAttrColor);
    uint64_t s = seed;
    auto u = [&] { s = s * 6364136223846793005ull + 1442695040888963407ull; return double(s >> 11) * 0x1.0p-53; };
    for (size_t i = 0; i < count; ++i) {
        const Vec3d x = g.origin + Vec3d(u() * g.n.x, u() * g.n.y, u() * g.n.z) * g.dx;
        const double mag = std::pow(10.0, 4 * u() - 2);  // 0.01 to 100 m/s
        p.push_back(x, Vec3d(u() - 0.5, u() - 0.5, u() - 0.5) * mag);
    }
    p.set_attributes(kAttrAge | kAttrId | kAttrSource | kAttrColor);
    for (size_t i = 0; i < count; ++i) {
        for (auto& a : p.affine) a[i] = float(u() * 20 - 10);
        p.age[i] = float(u() * 5);
        p.id[i] = uint32_t(i * 7 + 3);
        p.source[i] = uint32_t(i % 3);
        for (auto& c : p.color) c[i] = float(u());
    }
    return p;
}

GridSpec box(int n, double dx) {
    GridSpec g;
    g.n = {n, n + 3, n - 2};
    g.dx = dx;
    g.origin = {-0.3, 0.1, 2.0};
    return g;
}

struct Read {
    Vec3d x;
    std::array<float, 3> v;
    float age;
    int32_t source;
    std::array<float, 3> cd;
    openvdb::math::Mat3<float> affine;
};

/// Every point of the file through OpenVDB's API alone, by id.
std::map<int64_t, Read> read_with_openvdb(const std::string& path, size_t& count_meta) {
    namespace pts = openvdb::points;
    openvdb::initialize();
    openvdb::io::File file(path);
    file.open();
    auto grid = openvdb::gridPtrCast<pts::PointDataGrid>(file.readGrid("particles"));
    file.close();
    EXPECT_TRUE(grid);
    std::map<int64_t, Read> out;
    if (!grid) return out;
    count_meta = size_t(grid->metaValue<int64_t>("point_count"));
    for (auto leaf = grid->tree().cbeginLeaf(); leaf; ++leaf) {
        pts::AttributeHandle<openvdb::Vec3f> P(leaf->constAttributeArray("P")), v(leaf->constAttributeArray("v")),
            cd(leaf->constAttributeArray("Cd"));
        pts::AttributeHandle<float> age(leaf->constAttributeArray("age"));
        pts::AttributeHandle<int32_t> source(leaf->constAttributeArray("source"));
        pts::AttributeHandle<int64_t> id(leaf->constAttributeArray("id"));
        pts::AttributeHandle<openvdb::math::Mat3<float>> aff(leaf->constAttributeArray("affine"));
        for (auto idx = leaf->beginIndexOn(); idx; ++idx) {
            const openvdb::Vec3d w = grid->transform().indexToWorld(idx.getCoord().asVec3d() + openvdb::Vec3d(P.get(*idx)));
            const openvdb::Vec3f vel = v.get(*idx), c = cd.get(*idx);
            out[id.get(*idx)] = {Vec3d(w.x(), w.y(), w.z()), {vel.x(), vel.y(), vel.z()}, age.get(*idx), source.get(*idx),
                                 {c.x(), c.y(), c.z()}, aff.get(*idx)};
        }
    }
    return out;
}

std::string read_bytes(const std::string& path) { return test::read_text(path); }

/// A .vdb's bytes without the UUID OpenVDB draws for every file it writes (8-4-4-4-12 hex).
std::string without_uuid(std::string b) {
    auto hex = [](char c) { return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'); };
    for (size_t at = 0; at + 36 <= b.size(); ++at) {
        bool uuid = true;
        for (size_t k = 0; k < 36 && uuid; ++k) uuid = (k == 8 || k == 13 || k == 18 || k == 23) ? b[at + k] == '-' : hex(b[at + k]);
        if (uuid) return b.erase(at, 36);
    }
    ADD_FAILURE() << "no UUID in the file";
    return b;
}

}  // namespace

TEST(ParticleVdb, ReadThroughOpenVdbWithinTheQuantizationBoundAndVelocitiesExactOrHalf) {
    for (const double dx : {1.0 / 64, 0.37}) {
        const GridSpec g = box(24, dx);
        const Particles p = random_particles(20000, g, 11);
        for (const bool half_v : {false, true}) {
            const std::string d = test::temp_dir("particle_vdb_rt");
            const std::string path = d + "/frame_0007.vdb";
            const Particles back = surface::write_particles_vdb(path, p, g, half_v, true, p.attributes(), 7, 0.25);
            size_t meta = 0;
            const auto seen = read_with_openvdb(path, meta);
            ASSERT_EQ(seen.size(), p.size());
            EXPECT_EQ(meta, p.size());
            // 16 bits across a voxel, rounded: half a step, dx / 2¹⁷. The codec's float arithmetic
            // (65535·(v + ½) in float) adds up to about 1e-7 dx, the float positions their ulp.
            const double bound = dx / 131072.0 + 2e-7 * dx;
            double worst = 0, worst_v = 0;
            for (size_t i = 0; i < p.size(); ++i) {
                const Read& r = seen.at(int64_t(p.id[i]));
                const Vec3d x = p.position(i);
                for (int a = 0; a < 3; ++a) {
                    const double ulp = std::abs(x[a]) * 6e-8;
                    worst = std::max(worst, std::abs(r.x[a] - x[a]) - ulp);
                }
                const float v[3] = {p.vx[i], p.vy[i], p.vz[i]};
                for (int a = 0; a < 3; ++a) {
                    if (half_v) worst_v = std::max(worst_v, std::abs(double(r.v[a]) - v[a]) / std::max(std::abs(double(v[a])), 6.2e-5));
                    else ASSERT_EQ(r.v[a], v[a]);
                    ASSERT_EQ(r.cd[a], p.color[a][i]);
                }
                ASSERT_EQ(r.age, p.age[i]);
                ASSERT_EQ(r.source, int32_t(p.source[i]));
                for (int a = 0; a < 3; ++a)
                    for (int e = 0; e < 3; ++e) ASSERT_EQ(r.affine(a, e), p.affine[3 * a + e][i]);
            }
            std::printf("dx %.4g, %s velocity: position error %.3g dx (bound %.3g), velocity %.3g relative\n", dx,
                        half_v ? "half" : "float", worst / dx, bound / dx, worst_v);
            EXPECT_LE(worst, bound);
            if (half_v) {
                EXPECT_LE(worst_v, 1.0 / 2048);  // half's 11 significant bits, rounded
            }
            // flipsim's reader gives what the writer returned: the file's particles, bit for bit.
            const Particles again = surface::read_particles_vdb(path);
            ASSERT_EQ(again.size(), back.size());
            for (int c = 0; c < Particles::kChannels + Particles::kAffineChannels; ++c)
                EXPECT_EQ(again.channel(c), back.channel(c)) << "channel " << c;
            EXPECT_EQ(again.id, back.id);
            EXPECT_EQ(again.age, back.age);
            EXPECT_EQ(again.source, back.source);
            for (int c = 0; c < 3; ++c) EXPECT_EQ(again.color[c], back.color[c]);
        }
    }
}

TEST(ParticleVdb, SameBytesAtAnyThreadCountAndListedByVdbPrint) {
    const GridSpec g = box(20, 0.05);
    Particles p = random_particles(30000, g, 5);
    const std::string d = test::temp_dir("particle_vdb_threads");
    std::string first;
    for (int threads : {1, 2, 3}) {
        ThreadLimit limit(threads);
        const std::string path = d + "/t" + std::to_string(threads) + ".vdb";
        surface::write_particles_vdb(path, p, g, false, false, kAttrId, 3, 0.1);
        const std::string bytes = without_uuid(read_bytes(path));
        if (threads == 1) first = bytes;
        else EXPECT_TRUE(bytes == first) << threads << " threads: " << bytes.size() << " and " << first.size() << " bytes, not the same";
    }
    // Debian's libopenvdb-tools lists it as a points grid with its count.
    const std::string listing = d + "/listing.txt";
    ASSERT_EQ(std::system(("vdb_print -l " + d + "/t1.vdb > " + listing + " 2>&1").c_str()), 0) << test::read_text(listing);
    const std::string text = test::read_text(listing);
    EXPECT_NE(text.find("Name: particles"), std::string::npos) << text;
    EXPECT_NE(text.find("ptdataidx32"), std::string::npos) << text;  // the points tree's type
    EXPECT_NE(text.find("point_count: 30000"), std::string::npos) << text;
    // An empty frame is a file too, and reads back empty.
    surface::write_particles_vdb(d + "/empty.vdb", Particles{}, g, false, false, 0, 0, 0);
    EXPECT_TRUE(surface::read_particles_vdb(d + "/empty.vdb").empty());
}

TEST(ParticleVdb, BrokenOrForeignFilesAreNamedErrors) {
    const std::string d = test::temp_dir("particle_vdb_bad");
    test::write_text(d + "/junk.vdb", "not a vdb at all");
    try {
        surface::read_particles_vdb(d + "/junk.vdb");
        FAIL() << "no error";
    } catch (const InputError& e) {
        EXPECT_EQ(e.file, d + "/junk.vdb");
    }
    EXPECT_THROW(surface::read_particle_frame(d, 4, ParticleFormat::Vdb), InputError);  // missing
}

TEST(ParticleVdb, RunWritesThemAndMeshRebuildsItsSurfacesByteForByte) {
    const std::string d = test::temp_dir("particle_vdb_cli");
    test::write_text(d + "/s.json", R"({"domain": {"resolution": 20},
      "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.4, 0.6, 1], "color": [0.9, 0.3, 0.1]}],
      "output": {"frames": 3, "particle_format": "vdb", "particle_velocity": "half", "surface": {"enabled": true}}})");
    test::CliResult r = test::run_flipsim("run " + d + "/s.json --out " + d + "/o --threads 2 -q");
    ASSERT_EQ(r.code, 0) << r.err;
    for (int f = 0; f <= 3; ++f) {
        ASSERT_TRUE(fs::exists(d + "/o/particles/frame_000" + std::to_string(f) + ".vdb"));
        EXPECT_FALSE(fs::exists(d + "/o/particles/frame_000" + std::to_string(f) + ".ply"));
        fs::copy_file(d + "/o/surface/frame_000" + std::to_string(f) + ".ply", d + "/run_" + std::to_string(f) + ".ply");
    }
    const Particles p = surface::read_particle_frame(d + "/o", 3, ParticleFormat::Vdb);
    EXPECT_GT(p.size(), 10000u);
    EXPECT_TRUE(p.has(kAttrColor));
    r = test::run_flipsim("mesh " + d + "/o --threads 1 -q");
    ASSERT_EQ(r.code, 0) << r.err;
    for (int f = 0; f <= 3; ++f)
        EXPECT_TRUE(read_bytes(d + "/o/surface/frame_000" + std::to_string(f) + ".ply") == read_bytes(d + "/run_" + std::to_string(f) + ".ply"))
            << "frame " << f;
    // "half" is for the VDB only: the PLY has float velocities.
    r = test::run_flipsim("run " + d + "/s.json --set output.particle_format=ply --out " + d + "/o2 -q");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("output.particle_velocity"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("PLY has no half floats"), std::string::npos) << r.err;
}

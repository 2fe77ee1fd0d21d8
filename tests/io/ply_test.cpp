// Particle caches round-trip exactly, the header is what other tools expect, and a write that
// fails says which file and why.
#include <gtest/gtest.h>

#include <filesystem>

#include "flipsim/core/error.h"
#include "flipsim/particles/seeding.h"
#include "io/output.h"
#include "io/ply.h"
#include "../test_util.h"

using namespace flipsim;

TEST(Ply, WriteThenReadIsExact) {
    Particles p;
    for (int i = 0; i < 1000; ++i)
        p.push_back({hash_uniform(1, i, 0), hash_uniform(1, i, 1), -hash_uniform(1, i, 2)},
                    {1e-30 * i, -3.5e7 * i, hash_uniform(1, i, 3)});
    const std::string dir = test::temp_dir("ply");
    io::write_file_atomic(dir + "/f.ply", io::encode_particles_ply(p, "flipsim frame 3 time 0.1"));
    const Particles q = io::read_particles_ply(dir + "/f.ply");
    for (int c = 0; c < Particles::kChannels; ++c) EXPECT_EQ(q.channel(c), p.channel(c));
    const std::string text = test::read_text(dir + "/f.ply");
    EXPECT_EQ(text.rfind("ply\nformat binary_little_endian 1.0\ncomment flipsim frame 3 time 0.1\nelement vertex 1000\n"
                         "property float x\nproperty float y\nproperty float z\nproperty float vx\n"
                         "property float vy\nproperty float vz\nend_header\n", 0), 0u);
    EXPECT_FALSE(std::filesystem::exists(dir + "/f.ply.tmp"));
}

TEST(Ply, AStreamedFileHasTheEncodedBytes) {
    // More than two of the writer's 64 Ki-particle chunks, with every kind of property.
    Particles p;
    for (int i = 0; i < 150000; ++i)
        p.push_back({hash_uniform(2, i, 0), hash_uniform(2, i, 1), hash_uniform(2, i, 2)}, {hash_uniform(2, i, 3), -1.0 * i, 0.5});
    p.set_affine(true);
    p.set_attributes(kAttrAge | kAttrId | kAttrSource | kAttrColor);
    for (size_t i = 0; i < p.size(); ++i) {
        p.affine[4][i] = float(i);
        p.age[i] = 0.25f * float(i);
        p.id[i] = uint32_t(7 * i);
        p.source[i] = uint32_t(i % 5);
        p.color[1][i] = hash_uniform(3, int(i), 0);
    }
    const std::string dir = test::temp_dir("ply_stream");
    for (const Particles* q : std::initializer_list<const Particles*>{&p, nullptr}) {
        const Particles& x = q ? *q : Particles{};
        const bool affine = q != nullptr;
        const uint32_t attrs = q ? q->attributes() : 0;
        io::write_particles_ply(dir + "/s.ply", x, "flipsim frame 1 time 0.5", affine, attrs);
        EXPECT_TRUE(test::read_text(dir + "/s.ply") == io::encode_particles_ply(x, "flipsim frame 1 time 0.5", affine, attrs));
        EXPECT_FALSE(std::filesystem::exists(dir + "/s.ply.tmp"));
    }
}

TEST(Ply, EmptyCloudIsValid) {
    const std::string dir = test::temp_dir("ply_empty");
    io::write_file_atomic(dir + "/e.ply", io::encode_particles_ply(Particles{}));
    EXPECT_EQ(io::read_particles_ply(dir + "/e.ply").size(), 0u);
}

TEST(StatsCsv, HeaderHasTheContractColumnsInOrder) {
    const std::string h = io::StatsCsv::header();
    EXPECT_EQ(h.rfind("frame,time,substeps,particles,fluid_cells,liquid_volume,kinetic_energy,max_speed,"
                      "max_divergence,pressure_iterations,pressure_residual,wall_seconds,ms_binning,", 0), 0u);
    for (const char* s : {"ms_p2g", "ms_labels", "ms_forces", "ms_boundary", "ms_pressure", "ms_extrapolate",
                          "ms_g2p", "ms_advect", "ms_pushout", "ms_output"})
        EXPECT_NE(h.find(s), std::string::npos) << s;
    // Columns are only ever added at the end.
    EXPECT_NE(h.find(",ms_density,ms_output,pushed_particles,removed_particles,particles_in_solids,"
                     "reseeded_particles,thinned_particles,ms_density_control,ms_surface,ms_preview,pressure_converged,runaway_particles,"
                     "emitted_particles,drained_particles,emitted_volume,drained_volume,inflow_volume,outflow_volume,ms_sources,ms_viscosity,viscosity_iterations,"
                     "whitewater_spray,whitewater_foam,whitewater_bubbles,ms_whitewater\n"),
              std::string::npos);
}

TEST(Output, AFailedWriteNamesTheFileAndTheReasonAndLeavesNothing) {
    // The temporary file is /dev/full, which fails every write with ENOSPC, as a full disk does.
    const std::string dir = test::temp_dir("write_full");
    std::filesystem::create_symlink("/dev/full", dir + "/f.ply.tmp");
    try {
        io::write_file_atomic(dir + "/f.ply", std::string(1 << 16, 'x'));
        FAIL() << "the write did not fail";
    } catch (const WriteError& e) {
        EXPECT_NE(std::string(e.what()).find("cannot write '" + dir + "/f.ply': No space left on device"), std::string::npos)
            << e.what();
    }
    EXPECT_FALSE(std::filesystem::exists(dir + "/f.ply"));
    EXPECT_FALSE(std::filesystem::exists(std::filesystem::symlink_status(dir + "/f.ply.tmp")));
    // An unwritable place.
    EXPECT_THROW(io::write_file_atomic(dir + "/no/such/folder/f.ply", "x"), WriteError);
}

TEST(Ply, ACorruptHeaderIsAnInputErrorNotAHugeAllocation) {
    // Found by fuzz_particles: a second 'element vertex' line with a count past size_t made the
    // reader reserve without bound (std::length_error). Counts are now held to the file's size.
    const std::string dir = test::temp_dir("ply_corrupt");
    const std::string head = "ply\nformat binary_little_endian 1.0\n";
    const std::string props = "property float x\nproperty float y\nproperty float z\nproperty float vx\n"
                              "property float vy\nproperty float vz\nend_header\n";
    const std::string body(2 * 6 * sizeof(float), '\0');
    struct Case { std::string header, expect; };
    for (const Case& c : {Case{"element vertex 2\nelement vertex 11111111111111111111111111\n", "second 'element vertex'"},
                          Case{"element vertex 11111111111111111111111111\n", "expected a vertex count"},
                          Case{"element vertex 3\n", "file ends after 2 of 3 vertices"},
                          Case{"element vertex 100000000000000\n", "of 100000000000000 vertices"}}) {
        io::write_file_atomic(dir + "/c.ply", head + c.header + props + body);
        try {
            io::read_particles_ply(dir + "/c.ply");
            ADD_FAILURE() << "accepted: " << c.header;
        } catch (const InputError& e) {
            EXPECT_NE(std::string(e.what()).find(c.expect), std::string::npos) << e.what();
            EXPECT_NE(std::string(e.what()).find(dir + "/c.ply"), std::string::npos) << e.what();
        }
    }
    io::write_file_atomic(dir + "/ok.ply", head + "element vertex 2\n" + props + body);
    EXPECT_EQ(io::read_particles_ply(dir + "/ok.ply").size(), 2u);
}

TEST(Ply, AffinePropertiesRoundTripExactly) {
    Particles p;
    p.set_affine(true);
    for (int i = 0; i < 300; ++i) {
        p.push_back({hash_uniform(2, i, 0), hash_uniform(2, i, 1), hash_uniform(2, i, 2)}, {1.0 * i, -2.0, 0.5});
        for (int c = 0; c < Particles::kAffineChannels; ++c) p.affine[c].back() = float(hash_uniform(3, i, c) - 0.5) * 1e3f;
    }
    const std::string dir = test::temp_dir("ply_affine");
    io::write_file_atomic(dir + "/a.ply", io::encode_particles_ply(p, "", true));
    const Particles q = io::read_particles_ply(dir + "/a.ply");
    ASSERT_TRUE(q.affine_enabled());
    for (int c = 0; c < p.channel_count(); ++c) EXPECT_EQ(q.channel(c), p.channel(c)) << c;
    EXPECT_NE(test::read_text(dir + "/a.ply").find("property float czz\nend_header\n"), std::string::npos);
    // Written without them, the same particles read back without them.
    io::write_file_atomic(dir + "/b.ply", io::encode_particles_ply(p));
    EXPECT_FALSE(io::read_particles_ply(dir + "/b.ply").affine_enabled());
}

TEST(Ply, AttributesRoundTripExactlyInTheirOrderAndTypes) {
    Particles p;
    p.set_attributes(kAttrAge | kAttrId | kAttrSource | kAttrColor);
    for (int i = 0; i < 257; ++i) {
        p.push_back({hash_uniform(4, i, 0), hash_uniform(4, i, 1), hash_uniform(4, i, 2)}, {0.5 * i, 1.0, -1.0});
        p.age.back() = float(hash_uniform(5, i, 0)) * 30.0f;
        p.id.back() = uint32_t(4000000000u - uint32_t(i));
        p.source.back() = uint32_t(i % 5);
        for (int c = 0; c < 3; ++c) p.color[c].back() = color_of_byte(uint8_t((i * 7 + c * 50) % 256));
    }
    const std::string dir = test::temp_dir("ply_attributes");
    io::write_file_atomic(dir + "/a.ply", io::encode_particles_ply(p, "", false, p.attributes()));
    const std::string text = test::read_text(dir + "/a.ply");
    EXPECT_NE(text.find("property float vz\nproperty float age\nproperty int source\nproperty uint id\n"
                        "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"),
              std::string::npos);
    const Particles q = io::read_particles_ply(dir + "/a.ply");
    ASSERT_EQ(q.attributes(), p.attributes());
    EXPECT_EQ(q.age, p.age);
    EXPECT_EQ(q.id, p.id);
    EXPECT_EQ(q.source, p.source);
    for (int c = 0; c < 3; ++c) EXPECT_EQ(q.color[c], p.color[c]) << c;
    // Only some of them, and a property out of order is refused with its line.
    io::write_file_atomic(dir + "/b.ply", io::encode_particles_ply(p, "", false, kAttrId));
    EXPECT_EQ(io::read_particles_ply(dir + "/b.ply").attributes(), uint32_t(kAttrId));
    std::string swapped = text;
    const std::string in_order = "property int source\nproperty uint id\n";
    swapped.replace(swapped.find(in_order), in_order.size(), "property uint id\nproperty int source\n");
    io::write_file_atomic(dir + "/c.ply", swapped);
    try {
        io::read_particles_ply(dir + "/c.ply");
        ADD_FAILURE() << "accepted out-of-order properties";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find(dir + "/c.ply:12: unexpected property 'source'"), std::string::npos) << e.what();
    }
}

// A frame's copy gets its velocities back from its particle file (runner/run.cpp), 64 Ki
// particles at a time: exact across the chunk boundary, with affine properties and attributes
// between the records' velocities, and refused, naming the file, when the count differs.
TEST(Ply, VelocitiesReadBackExactlyIntoAFramesCopy) {
    const std::string dir = test::temp_dir("ply_velocities");
    for (const bool rich : {false, true}) {
        Particles p;
        p.set_affine(rich);
        if (rich) p.set_attributes(kAttrAge | kAttrId | kAttrColor);
        const size_t n = (size_t(1) << 16) + 1234;
        for (size_t i = 0; i < n; ++i) {
            p.push_back({hash_uniform(6, i, 0), hash_uniform(6, i, 1), hash_uniform(6, i, 2)},
                        {hash_uniform(7, i, 0) - 0.5, 1e-30 * double(i), -3.5e7 * hash_uniform(7, i, 1)});
            if (rich) {
                for (int c = 0; c < Particles::kAffineChannels; ++c) p.affine[c].back() = float(c) + 0.25f;
                p.age.back() = 2.0f;
                p.id.back() = uint32_t(i);
            }
        }
        const std::string path = dir + (rich ? "/rich.ply" : "/plain.ply");
        io::write_particles_ply(path, p, "", rich, p.attributes());
        Particles copy = p;
        std::vector<float>().swap(copy.vx);
        std::vector<float>().swap(copy.vy);
        std::vector<float>().swap(copy.vz);
        io::read_particle_velocities(path, copy);
        EXPECT_EQ(copy.vx, p.vx) << rich;
        EXPECT_EQ(copy.vy, p.vy) << rich;
        EXPECT_EQ(copy.vz, p.vz) << rich;
        EXPECT_EQ(copy.x, p.x) << "the positions are not touched";
    }
    Particles fewer;
    fewer.push_back({0.5, 0.5, 0.5}, {1, 2, 3});
    try {
        io::read_particle_velocities(dir + "/plain.ply", fewer);
        FAIL() << "a count that differs is refused";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("plain.ply"), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("not the frame's 1"), std::string::npos) << e.what();
    }
}

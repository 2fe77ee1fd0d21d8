// Mesh files: every format reads the same closed cube; each class of broken file gives one
// InputError naming the file (and the line for text formats).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "flipsim/core/error.h"
#include "io/mesh_io.h"
#include "../test_util.h"

using namespace flipsim;

namespace {
const double kCube[8][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
// Outward quads, 0-based.
const int kQuads[6][4] = {{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4}, {2, 3, 7, 6}, {1, 2, 6, 5}, {0, 4, 7, 3}};

std::string cube_obj() {
    std::string s = "# cube\no cube\n";
    for (const auto& v : kCube) s += "v " + std::to_string(v[0]) + " " + std::to_string(v[1]) + " " + std::to_string(v[2]) + "\n";
    s += "vn 0 0 1\n";
    for (const auto& q : kQuads)  // mixed index styles
        s += "f " + std::to_string(q[0] + 1) + "//1 " + std::to_string(q[1] + 1) + " " + std::to_string(q[2] - 8) +
             " " + std::to_string(q[3] + 1) + "/1/1\n";
    return s;
}
std::string cube_ply_ascii() {
    std::string s = "ply\nformat ascii 1.0\ncomment test\nelement vertex 8\nproperty float x\nproperty float y\n"
                    "property float z\nproperty uchar red\nelement face 6\nproperty list uchar int vertex_indices\nend_header\n";
    for (const auto& v : kCube) s += std::to_string(v[0]) + " " + std::to_string(v[1]) + " " + std::to_string(v[2]) + " 255\n";
    for (const auto& q : kQuads) s += "4 " + std::to_string(q[0]) + " " + std::to_string(q[1]) + " " + std::to_string(q[2]) + " " + std::to_string(q[3]) + "\n";
    return s;
}
template <class T> void put(std::string& s, T v, bool big) {
    char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    if (big) std::reverse(b, b + sizeof(T));
    s.append(b, sizeof(T));
}
std::string cube_ply_binary(bool big) {
    std::string s = std::string("ply\nformat ") + (big ? "binary_big_endian" : "binary_little_endian") +
                    " 1.0\nelement vertex 8\nproperty double x\nproperty double y\nproperty double z\n"
                    "element face 6\nproperty list uchar uint vertex_indices\nend_header\n";
    for (const auto& v : kCube) for (double c : v) put(s, c, big);
    for (const auto& q : kQuads) {
        put(s, uint8_t(4), big);
        for (int i : q) put(s, uint32_t(i), big);
    }
    return s;
}
std::string cube_stl_ascii() {
    std::string s = "solid cube\n";
    for (const auto& q : kQuads)
        for (int t = 0; t < 2; ++t) {
            const int c[3] = {q[0], q[1 + t], q[2 + t]};
            s += "  facet normal 0 0 0\n    outer loop\n";
            for (int i : c) s += "      vertex " + std::to_string(kCube[i][0]) + " " + std::to_string(kCube[i][1]) + " " + std::to_string(kCube[i][2]) + "\n";
            s += "    endloop\n  endfacet\n";
        }
    return s + "endsolid cube\n";
}
std::string cube_stl_binary() {
    std::string s(80, ' ');
    put(s, uint32_t(12), false);
    for (const auto& q : kQuads)
        for (int t = 0; t < 2; ++t) {
            for (int k = 0; k < 3; ++k) put(s, 0.0f, false);
            const int c[3] = {q[0], q[1 + t], q[2 + t]};
            for (int i : c) for (double x : kCube[i]) put(s, float(x), false);
            put(s, uint16_t(0), false);
        }
    return s;
}
void expect_closed_unit_cube(const TriangleMesh& m) {
    EXPECT_EQ(m.vertices.size(), 8u);
    EXPECT_EQ(m.triangles.size(), 12u);
    const MeshReport r = inspect_mesh(m);
    EXPECT_EQ(r.boundary_edges, 0u);
    EXPECT_EQ(r.nonmanifold_edges, 0u);
    EXPECT_NEAR(winding_number(m, {0.5, 0.5, 0.5}), 1.0, 1e-9);  // outward winding kept
    EXPECT_NEAR(winding_number(m, {1.5, 0.5, 0.5}), 0.0, 1e-9);
}
std::string error_of(const std::string& path) {
    try {
        io::read_mesh(path);
    } catch (const InputError& e) {
        return e.what();
    }
    return "";
}
}  // namespace

TEST(MeshIo, EveryFormatReadsTheSameCube) {
    const std::string d = test::temp_dir("mesh_formats");
    const std::pair<std::string, std::string> files[] = {
        {"cube.obj", cube_obj()}, {"cube.ply", cube_ply_ascii()}, {"cube_le.PLY", cube_ply_binary(false)},
        {"cube_be.ply", cube_ply_binary(true)}, {"cube.stl", cube_stl_ascii()}, {"cube_bin.stl", cube_stl_binary()}};
    for (const auto& [name, text] : files) {
        SCOPED_TRACE(name);
        test::write_text(d + "/" + name, text);
        expect_closed_unit_cube(io::read_mesh(d + "/" + name));
    }
}

TEST(MeshIo, BrokenFilesNameTheFileAndLine) {
    const std::string d = test::temp_dir("mesh_errors");
    auto write = [&](const std::string& name, const std::string& text) {
        test::write_text(d + "/" + name, text);
        return d + "/" + name;
    };
    std::string e = error_of(d + "/missing.obj");
    EXPECT_NE(e.find("missing.obj: cannot read mesh file: no such file"), std::string::npos) << e;
    std::string p = write("parse.obj", "v 0 0 0\nv 1 0 0\nv 0 one 0\nf 1 2 3\n");
    e = error_of(p);
    EXPECT_NE(e.find(p + ":3: expected a number for vertex y, got 'one'"), std::string::npos) << e;
    p = write("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n");
    e = error_of(p);
    EXPECT_NE(e.find(p + ":5: vertex index 9 is out of range (the file has 3 vertices)"), std::string::npos) << e;
    p = write("nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n");
    e = error_of(p);
    EXPECT_NE(e.find(p + ":2: vertex x is not finite"), std::string::npos) << e;
    p = write("range.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                           "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n");
    e = error_of(p);
    EXPECT_NE(e.find(p + ":13: vertex index 7 is out of range"), std::string::npos) << e;
    std::string trunc = cube_ply_binary(false);
    trunc.resize(trunc.size() - 10);
    p = write("trunc.ply", trunc);
    e = error_of(p);
    EXPECT_NE(e.find("truncated binary PLY"), std::string::npos) << e;
    p = write("empty.obj", "# nothing\nv 0 0 0\n");
    EXPECT_NE(error_of(p).find("the mesh has no triangles"), std::string::npos);
    p = write("cube.fbx", "x");
    EXPECT_NE(error_of(p).find("unknown mesh format '.fbx'"), std::string::npos);
}

TEST(MeshIo, OpenAndDegenerateMeshesWarn) {
    TriangleMesh m;
    m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {2, 0, 0}};
    m.triangles = {{0, 1, 2}, {0, 1, 3}};  // the second is degenerate (collinear)
    const auto w = io::mesh_warnings("m.obj", inspect_mesh(m));
    ASSERT_EQ(w.size(), 2u);
    EXPECT_NE(w[0].find("m.obj: warning: 1 degenerate"), std::string::npos);
    EXPECT_NE(w[1].find("the mesh is open (3 boundary edges)"), std::string::npos);
}

TEST(MeshIo, MalformedPlyAndStlStructureIsAnError) {
    const std::string d = test::temp_dir("mesh_errors2");
    auto err = [&](const std::string& name, const std::string& text) {
        test::write_text(d + "/" + name, text);
        return error_of(d + "/" + name);
    };
    const std::string head = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                             "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
    EXPECT_NE(err("extra.ply", head + "0 0 0 9\n1 0 0\n0 1 0\n3 0 1 2\n").find(":10: too many values"), std::string::npos);
    EXPECT_NE(err("frac.ply", head + "0 0 0\n1 0 0\n0 1 0\n3 0 1.5 2\n").find(":13: expected an integer"), std::string::npos);
    EXPECT_NE(err("tail.ply", head + "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n7 7\n").find(":14: unexpected data after the last element"), std::string::npos);
    std::string stl = cube_stl_ascii();
    stl.resize(stl.rfind("endloop"));
    EXPECT_NE(err("cut.stl", stl).find("the file ends inside this facet's loop"), std::string::npos);
    EXPECT_NE(err("loose.stl", "solid x\nvertex 0 0 0\n").find(":2: 'vertex' outside an 'outer loop'"), std::string::npos);
}

// A header's counts cannot make the reader work for longer than its file is long: each input
// (fuzz/corpus/mesh_ply/regress_*, replayed with a 1 s limit as fuzz.replay.mesh_ply) is
// refused with a message naming the file, the place and the element or list that cannot fit.
TEST(MeshIo, PlyCountsTheFileCannotHoldAreRefusedAtOnce) {
    const std::string dir = std::string(FLIPSIM_SOURCE_DIR) + "/fuzz/corpus/mesh_ply/";
    const std::pair<const char*, const char*> cases[] = {
        {"regress_ff_element_1222222222_empty_rows.ply",
         ":3: the header declares 1222222222 rows of element 'vert\\xff\\xff\\xff\\xff\\xff\\xff\\xff\\xff\\xff\\xff5ex' but no properties"},
        {"regress_binary_junk_2000000000_empty_rows.ply", ":3: the header declares 2000000000 rows of element 'junk' but no properties"},
        {"regress_ascii_junk_2000000000_empty_rows.ply", ":3: the header declares 2000000000 rows of element 'junk' but no properties"},
        {"regress_ascii_vertex_count_1e9.ply",
         ":3: the header declares 1000000000 rows of element 'vertex' of at least 6 bytes each, but only 26 bytes of data are left"},
        {"regress_binary_vertex_count_2e18.ply",
         ":3: the header declares 2000000000000000000 rows of element 'vertex' of at least 13 bytes each, but only 100 bytes"},
        {"regress_be_face_count_1500000000.ply",
         ":7: the header declares 1500000000 rows of element 'face' of at least 1 byte each, but only 52 bytes of data are left"},
        {"regress_binary_list_length_1e9.ply",
         ":face 0: a list of 1000000000 values of 4 bytes each, but the file ends after 12 more bytes (truncated binary PLY data)"},
        {"regress_ascii_list_length_255.ply", ":14: a list of 255 values, but only 3 follow on this line"},
    };
    for (const auto& [name, message] : cases) {
        SCOPED_TRACE(name);
        const std::string e = error_of(dir + name);
        EXPECT_NE(e.find(dir + name + message), std::string::npos) << e;
    }
}

// The same holds for valid files: a count that fits exactly still reads, whatever the layout.
TEST(MeshIo, PlyWithElementsOfEveryShapeStillReads) {
    const std::string d = test::temp_dir("mesh_ply_shapes");
    // An unknown element before the vertices, with a list and a scalar, and zero rows of another.
    std::string s = "ply\nformat binary_little_endian 1.0\nelement material 2\nproperty list uchar float k\nproperty uchar id\n"
                    "element empty 0\nelement vertex 8\nproperty double x\nproperty double y\nproperty double z\n"
                    "element face 6\nproperty list uchar uint vertex_indices\nend_header\n";
    put(s, uint8_t(2), false), put(s, 1.0f, false), put(s, 2.0f, false), put(s, uint8_t(7), false);
    put(s, uint8_t(0), false), put(s, uint8_t(8), false);
    const std::string cube = cube_ply_binary(false);
    s += cube.substr(cube.find("end_header\n") + 11);
    test::write_text(d + "/cube.ply", s);
    expect_closed_unit_cube(io::read_mesh(d + "/cube.ply"));
    // The ASCII cube without its last newline: the last value needs no separator.
    std::string a = cube_ply_ascii();
    a.pop_back();
    test::write_text(d + "/cube_ascii.ply", a);
    expect_closed_unit_cube(io::read_mesh(d + "/cube_ascii.ply"));
}

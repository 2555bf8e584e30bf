#include "reconstruct/mesh_io.hpp"

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include <gtest/gtest.h>

#include "reconstruct/mesh_check.hpp"

namespace lamina::reconstruct {
namespace {

namespace fs = std::filesystem;

TriangleMesh tetrahedron_far_away() {
  TriangleMesh mesh;
  mesh.vertices = {{150.25, 140.5, 10}, {151.25, 140.5, 10}, {150.25, 141.5, 10}, {150.25, 140.5, 11.125}};
  mesh.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  return mesh;
}

class MeshIo : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("lamina_mesh_io_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path file(const std::string& name) const { return dir_ / name; }
  fs::path write_text(const std::string& name, const std::string& text) const {
    std::ofstream(file(name), std::ios::binary) << text;
    return file(name);
  }
  fs::path dir_;
};

TEST(MeshFormat, ComesFromTheExtensionInAnyCase) {
  EXPECT_EQ(mesh_format_from_path("a/b.ply"), MeshFormat::ply);
  EXPECT_EQ(mesh_format_from_path("B.STL"), MeshFormat::stl);
  EXPECT_EQ(mesh_format_from_path("x.Obj"), MeshFormat::obj);
  EXPECT_EQ(mesh_format_from_path("x.off"), MeshFormat::off);
  EXPECT_EQ(mesh_format_from_path("x.vtk"), std::nullopt);
  EXPECT_EQ(mesh_format_from_path("ply"), std::nullopt);
  EXPECT_EQ(mesh_format_from_name("stl"), MeshFormat::stl);
}

TEST_F(MeshIo, EveryFormatReadsBackTheSameClosedMesh) {
  const TriangleMesh mesh = tetrahedron_far_away();
  for (const char* name : {"t.ply", "t.off", "t.obj", "t.stl"}) {
    SCOPED_TRACE(name);
    write_mesh_file(mesh, file(name));
    const TriangleMesh back = read_mesh_file(file(name));
    ASSERT_EQ(back.vertices.size(), mesh.vertices.size());  // STL: vertices merged again by the reader
    ASSERT_EQ(back.triangles.size(), mesh.triangles.size());
    const MeshCheck c = check_mesh(back);
    EXPECT_TRUE(c.closed && c.manifold && c.outward);
    EXPECT_NEAR(c.volume, check_mesh(mesh).volume, 1e-4);
    // Same triangles, as sets of positions (STL may renumber vertices).
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t)
      for (int k = 0; k < 3; ++k) {
        const Point3 a = mesh.vertices[mesh.triangles[t][k]], b = back.vertices[back.triangles[t][k]];
        EXPECT_NEAR(a.x, b.x, 1e-4);
        EXPECT_NEAR(a.y, b.y, 1e-4);
        EXPECT_NEAR(a.z, b.z, 1e-4);
      }
  }
}

TEST_F(MeshIo, TextFormatsAreExact) {
  TriangleMesh mesh = tetrahedron_far_away();
  mesh.vertices[3].z = 11.000000000000002;  // one ulp-ish above 11: floats could not keep it
  for (const char* name : {"t.off", "t.obj"}) {
    write_mesh_file(mesh, file(name));
    EXPECT_EQ(read_mesh_file(file(name)).vertices, mesh.vertices) << name;
  }
}

TEST_F(MeshIo, BinaryLayoutsHaveTheExpectedSize) {
  const TriangleMesh mesh = tetrahedron_far_away();
  EXPECT_EQ(encode_mesh(mesh, MeshFormat::stl).size(), 84u + 50u * 4u);
  const std::string ply = encode_mesh(mesh, MeshFormat::ply);
  const std::size_t header = ply.find("end_header\n") + 11;
  EXPECT_EQ(ply.substr(0, 36), "ply\nformat binary_little_endian 1.0\n");
  EXPECT_EQ(ply.size() - header, 4u * 12u + 4u * 13u);
}

TEST_F(MeshIo, QuadsAreSplitIntoTriangles) {
  const auto path = write_text("q.off", "OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n");
  const TriangleMesh mesh = read_mesh_file(path);
  EXPECT_EQ(mesh.triangles.size(), 2u);
}

void expect_error(const fs::path& path, const std::string& fragment) {
  try {
    read_mesh_file(path);
    ADD_FAILURE() << "no error for " << path;
  } catch (const MeshIoError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(path.string()), std::string::npos) << what;
    EXPECT_NE(what.find(fragment), std::string::npos) << what;
  }
}

TEST_F(MeshIo, BadFilesNameTheFileAndTheProblem) {
  expect_error(file("missing.off"), "no such file");
  expect_error(write_text("a.xyz", "whatever"), "unknown mesh format");
  expect_error(write_text("e.off", ""), "not a valid off file");
  expect_error(write_text("t.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n"), "not a valid off file");
  expect_error(write_text("i.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n"), "not a valid off");
  expect_error(write_text("g.ply", "ply\nformat ascii 1.0\nelement vertex 2\nend_header\nfoo\n"), "ply");
  expect_error(write_text("n.obj", "v 0 0 0\nv 1 0 0\nv 0 nan 0\nf 1 2 3\n"), "obj");
}

TEST_F(MeshIo, WritingNamesTheFile) {
  const fs::path target = file("no/such/dir/x.ply");
  try {
    write_mesh_file(tetrahedron_far_away(), target);
    ADD_FAILURE() << "no error";
  } catch (const MeshIoError& e) {
    EXPECT_NE(std::string(e.what()).find(target.string()), std::string::npos) << e.what();
  }
  EXPECT_THROW(write_mesh_file(tetrahedron_far_away(), file("x.vrml")), MeshIoError);
}

TEST(MeshIoCgal, ReadsTheElephant) {
  const TriangleMesh mesh = read_mesh_file(fs::path(LAMINA_CGAL_MESHES) / "elephant.off");
  EXPECT_GT(mesh.triangles.size(), 1000u);
  EXPECT_TRUE(check_mesh(mesh).closed);
}

// Rounding to float32 on purpose (issue 20): two tetrahedra whose facing
// faces are 1e-6 mm apart at x = 100 mm (float32 steps by 7.6e-6 mm there).
// Rounded, they would overlap; the PLY keeps double precision instead, and
// the STL, which cannot, is refused with a clear error.
TriangleMesh near_touching_tetrahedra() {
  TriangleMesh mesh;
  const double gap = 1e-6;
  mesh.vertices = {{99, 0, 0}, {100, 0, 0}, {100, 1, 0}, {100, 0, 1},
                   {100 + gap, 0.1, 0.1}, {101, 0.1, 0.1}, {100 + gap, 0.6, 0.1}, {100 + gap, 0.1, 0.6}};
  // Outward: each tetrahedron's fourth corner sees three faces, all turned out.
  mesh.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}, {4, 6, 5}, {4, 5, 7}, {4, 7, 6}, {5, 6, 7}};
  for (auto& t : mesh.triangles) {
    const Point3 &a = mesh.vertices[t[0]], &b = mesh.vertices[t[1]], &c = mesh.vertices[t[2]];
    const double nx = (b.y - a.y) * (c.z - a.z) - (b.z - a.z) * (c.y - a.y);
    const double ny = (b.z - a.z) * (c.x - a.x) - (b.x - a.x) * (c.z - a.z);
    const double nz = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
    const std::size_t first = t[0] < 4 ? 0 : 4;
    double cx = 0, cy = 0, cz = 0;
    for (std::size_t k = first; k < first + 4; ++k) cx += mesh.vertices[k].x / 4, cy += mesh.vertices[k].y / 4, cz += mesh.vertices[k].z / 4;
    if (nx * (a.x - cx) + ny * (a.y - cy) + nz * (a.z - cz) < 0) std::swap(t[1], t[2]);
  }
  return mesh;
}

TEST_F(MeshIo, RoundingThatWouldBreakTheMeshKeepsThePlyInDouble) {
  const TriangleMesh mesh = near_touching_tetrahedra();
  ASSERT_EQ(check_mesh(mesh).self_intersections, 0u);
  TriangleMesh rounded = mesh;
  for (Point3& v : rounded.vertices) v = {to_float_grid(v.x), to_float_grid(v.y), to_float_grid(v.z)};
  ASSERT_GT(check_mesh(rounded).self_intersections, 0u) << "the case must be one that float32 breaks";
  write_mesh_file(mesh, file("near.ply"));
  std::ifstream in(file("near.ply"), std::ios::binary);
  std::string header;
  std::getline(in, header, 'e');  // up to "element"
  std::string all((std::istreambuf_iterator<char>(in)), {});
  EXPECT_NE(all.find("property double x"), std::string::npos);
  const TriangleMesh back = read_mesh_file(file("near.ply"));
  ASSERT_EQ(back.vertices.size(), mesh.vertices.size());
  for (std::size_t v = 0; v < mesh.vertices.size(); ++v) EXPECT_EQ(back.vertices[v], mesh.vertices[v]);
  const MeshCheck c = check_mesh(back);
  EXPECT_TRUE(c.closed && c.manifold && c.outward);
  EXPECT_EQ(c.self_intersections, 0u);
  try {
    write_mesh_file(mesh, file("near.stl"));
    FAIL() << "an STL that rounding breaks must be refused";
  } catch (const MeshIoError& e) {
    EXPECT_NE(std::string(e.what()).find("near.stl"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("float32"), std::string::npos) << e.what();
  }
  // OFF and OBJ print every digit: exact.
  for (const char* name : {"near.off", "near.obj"}) {
    write_mesh_file(mesh, file(name));
    EXPECT_EQ(check_mesh(read_mesh_file(file(name))).self_intersections, 0u) << name;
  }
}

TEST_F(MeshIo, AMeshOnTheFloatGridIsWrittenInFloat) {
  write_mesh_file(tetrahedron_far_away(), file("t.ply"));
  std::ifstream in(file("t.ply"), std::ios::binary);
  std::string all((std::istreambuf_iterator<char>(in)), {});
  EXPECT_NE(all.find("property float x"), std::string::npos);
  EXPECT_EQ(all.find("property double"), std::string::npos);
}

}  // namespace
}  // namespace lamina::reconstruct


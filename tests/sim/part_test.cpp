// Parts: real CGAL meshes load closed and land where --scale/--place say;
// polygon soups are repaired and say so; open meshes are refused.

#include "sim/part.hpp"

#include <gtest/gtest.h>
#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "sim/primitives.hpp"

namespace lamina::sim {
namespace {

std::string mesh_path(const char* name) { return std::string(LAMINA_CGAL_MESHES) + "/" + name; }

std::filesystem::path temp_dir() {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("lamina_part_test_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
                    ::testing::UnitTest::GetInstance()->current_test_info()->name());
  std::filesystem::create_directories(dir);
  return dir;
}

double signed_volume(const TriangleMesh& m) {
  double sum = 0;
  for (const auto& t : m.triangles) {
    const Vec3 a = m.vertices[t[0]], b = m.vertices[t[1]], c = m.vertices[t[2]];
    sum += a.x * (b.y * c.z - b.z * c.y) - a.y * (b.x * c.z - b.z * c.x) + a.z * (b.x * c.y - b.y * c.x);
  }
  return sum / 6;
}

TEST(Part, ElephantLoadsClosedAndIsPlacedByItsBoundingBoxBottomCentre) {
  const auto raw = Part::load(mesh_path("elephant.off"));
  EXPECT_TRUE(raw->closed());
  EXPECT_GT(raw->mesh().triangles.size(), 1000u);
  const Box3 r = raw->bounding_box();
  const auto placed = Part::load(mesh_path("elephant.off"), PartOptions{100.0, Vec3{150, 140, 5}, false, nullptr});
  const Box3 b = placed->bounding_box();
  EXPECT_NEAR((b.min.x + b.max.x) / 2, 150, 1e-9);
  EXPECT_NEAR((b.min.y + b.max.y) / 2, 140, 1e-9);
  EXPECT_NEAR(b.min.z, 5, 1e-9);
  EXPECT_NEAR(b.max.x - b.min.x, 100 * (r.max.x - r.min.x), 1e-9);
  EXPECT_NEAR(b.max.z - b.min.z, 100 * (r.max.z - r.min.z), 1e-9);
  EXPECT_GT(signed_volume(placed->mesh()), 0);  // outward oriented
  // A point above the box is outside, the surface is at distance zero from itself.
  EXPECT_FALSE(placed->inside({150, 140, b.max.z + 1}));
  const Vec3 v = placed->mesh().vertices[0];
  EXPECT_NEAR(placed->distance(v), 0, 1e-12);
}

TEST(Part, HandleIsClosed) {
  const auto part = Part::load(mesh_path("handle.off"), PartOptions{1.0, Vec3{0, 0, 0}, false, nullptr});
  EXPECT_TRUE(part->closed());
  EXPECT_GT(signed_volume(part->mesh()), 0);
}

TEST(Part, OpenMeshIsRefusedUnlessAllowed) {
  TriangleMesh box = make_box(10, 10, 10);
  box.triangles.pop_back();  // a hole in the +x face
  try {
    (void)Part::from_mesh(box, {}, "holey-box");
    FAIL() << "an open mesh was accepted";
  } catch (const PartError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("holey-box"), std::string::npos) << what;
    EXPECT_NE(what.find("not closed"), std::string::npos) << what;
    EXPECT_NE(what.find("--allow-open"), std::string::npos) << what;
  }
  PartOptions allow;
  allow.allow_open = true;
  const auto part = Part::from_mesh(box, allow, "holey-box");
  EXPECT_FALSE(part->closed());
  EXPECT_FALSE(part->inside({0, 0, 5}));
}

TEST(Part, PolygonSoupIsRepairedAndSaysSo) {
  // A box written as a soup: every triangle with its own three points, and
  // half the triangles flipped. Plus a degenerate triangle.
  const TriangleMesh box = make_box(10, 20, 30);
  const auto path = temp_dir() / "soup.off";
  {
    std::ofstream out(path);
    out << "OFF\n" << box.triangles.size() * 3 + 3 << " " << box.triangles.size() + 1 << " 0\n";
    for (const auto& t : box.triangles)
      for (auto i : t) out << box.vertices[i].x << " " << box.vertices[i].y << " " << box.vertices[i].z << "\n";
    out << "1 1 1\n1 1 1\n2 2 2\n";
    for (std::size_t f = 0; f < box.triangles.size(); ++f) {
      const std::size_t b = 3 * f;
      if (f % 2) out << "3 " << b << " " << b + 2 << " " << b + 1 << "\n";
      else out << "3 " << b << " " << b + 1 << " " << b + 2 << "\n";
    }
    const std::size_t d = box.triangles.size() * 3;
    out << "3 " << d << " " << d + 1 << " " << d + 2 << "\n";
  }
  std::ostringstream log;
  auto logger = std::make_shared<spdlog::logger>("part", std::make_shared<spdlog::sinks::ostream_sink_mt>(log));
  const auto part = Part::load(path.string(), PartOptions{1.0, std::nullopt, false, logger});
  EXPECT_TRUE(part->closed());
  EXPECT_TRUE(part->report().repaired);
  EXPECT_GT(part->report().merged_points, 0u);
  EXPECT_EQ(part->report().removed_polygons, 1u);
  EXPECT_TRUE(part->report().reoriented);
  EXPECT_EQ(part->mesh().vertices.size(), 8u);
  EXPECT_EQ(part->mesh().triangles.size(), 12u);
  EXPECT_NEAR(signed_volume(part->mesh()), 10 * 20 * 30, 1e-9);
  EXPECT_TRUE(part->inside({0, 0, 15}));
  EXPECT_NE(log.str().find("repaired"), std::string::npos) << log.str();
}

TEST(Part, InsideOutMeshIsTurnedOutward) {
  TriangleMesh box = make_box(4, 4, 4);
  for (auto& t : box.triangles) std::swap(t[1], t[2]);
  const auto part = Part::from_mesh(box);
  EXPECT_TRUE(part->report().reoriented);
  EXPECT_NEAR(signed_volume(part->mesh()), 64, 1e-9);
}

TEST(Part, ReadsStlAndObj) {
  const TriangleMesh box = make_box(2, 4, 6);
  const auto dir = temp_dir();
  {
    std::ofstream stl(dir / "box.stl");
    stl << "solid box\n";
    for (const auto& t : box.triangles) {
      stl << " facet normal 0 0 0\n  outer loop\n";
      for (auto i : t) stl << "   vertex " << box.vertices[i].x << " " << box.vertices[i].y << " " << box.vertices[i].z << "\n";
      stl << "  endloop\n endfacet\n";
    }
    stl << "endsolid box\n";
    std::ofstream obj(dir / "box.obj");
    for (const Vec3& v : box.vertices) obj << "v " << v.x << " " << v.y << " " << v.z << "\n";
    for (const auto& t : box.triangles) obj << "f " << t[0] + 1 << " " << t[1] + 1 << " " << t[2] + 1 << "\n";
  }
  for (const char* name : {"box.stl", "box.obj"}) {
    SCOPED_TRACE(name);
    const auto part = Part::load((dir / name).string(), PartOptions{10.0, Vec3{0, 0, 0}, false, nullptr});
    EXPECT_TRUE(part->closed());
    EXPECT_EQ(part->mesh().vertices.size(), 8u);
    EXPECT_NEAR(signed_volume(part->mesh()), 1000 * 2 * 4 * 6, 1e-6);
    EXPECT_NEAR(part->bounding_box().max.z, 60, 1e-9);
  }
}

TEST(Part, BadInputsGiveClearErrors) {
  EXPECT_THROW((void)Part::load("/nonexistent/part.off"), PartError);
  EXPECT_THROW((void)Part::load("torus:10,20"), PartError);  // r >= R
  EXPECT_THROW((void)Part::load("sphere:25", PartOptions{-1.0, std::nullopt, false, nullptr}), PartError);
  const auto garbage = temp_dir() / "garbage.off";
  std::ofstream(garbage) << "this is not a mesh\n";
  EXPECT_THROW((void)Part::load(garbage.string()), PartError);
}

TEST(Part, SegmentAndTriangleQueries) {
  const auto part = Part::from_mesh(make_box(10, 10, 10));
  EXPECT_TRUE(part->intersects_segment({0, 0, 5}, {0, 0, 20}));
  EXPECT_FALSE(part->intersects_segment({0, 0, 11}, {0, 0, 20}));
  EXPECT_TRUE(part->intersects_triangle({-20, 0, 5}, {20, 0, 5}, {0, 0, 30}));
  EXPECT_FALSE(part->intersects_triangle({-20, 0, 11}, {20, 0, 11}, {0, 0, 30}));
  EXPECT_NEAR(part->closest_point({0, 0, 20}).z, 10, 1e-12);
}

}  // namespace
}  // namespace lamina::sim

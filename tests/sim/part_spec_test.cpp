#include "sim/part_spec.hpp"

#include <gtest/gtest.h>

namespace lamina::sim {
namespace {

TEST(PartSpec, ParsesPrimitivesWithTheirParameters) {
  const auto torus = parse_part_spec("torus:30,10");
  EXPECT_EQ(torus.kind, PartSpec::Kind::primitive);
  EXPECT_EQ(torus.name, "torus");
  EXPECT_EQ(torus.parameters, (std::vector<double>{30, 10}));
  EXPECT_EQ(parse_part_spec("box:10,20,30.5").parameters, (std::vector<double>{10, 20, 30.5}));
}

TEST(PartSpec, AnythingElseIsAMeshFile) {
  const auto mesh = parse_part_spec("/usr/share/data/meshes/elephant.off");
  EXPECT_EQ(mesh.kind, PartSpec::Kind::mesh_file);
  EXPECT_EQ(mesh.name, "/usr/share/data/meshes/elephant.off");
}

TEST(PartSpec, RejectsWrongArityAndBadNumbers) {
  EXPECT_THROW(parse_part_spec("sphere:1,2"), PartSpecError);
  EXPECT_THROW(parse_part_spec("sphere:"), PartSpecError);
  EXPECT_THROW(parse_part_spec("sphere:-3"), PartSpecError);
  EXPECT_THROW(parse_part_spec("torus:30,abc"), PartSpecError);
  EXPECT_THROW(parse_part_spec("sphere:nan"), PartSpecError);
  EXPECT_THROW(parse_part_spec(""), PartSpecError);
}

}  // namespace
}  // namespace lamina::sim

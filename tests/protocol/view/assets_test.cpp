#include "protocol/view/assets.hpp"

#include <fstream>
#include <iterator>
#include <string>

#include <gtest/gtest.h>

namespace lamina::protocol::view {
namespace {

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

TEST(ViewAssets, ServeTheSourceFilesByteForByte) {
  const std::string source = LAMINA_SOURCE_DIR;
  const struct {
    const char* url;
    std::string file;
  } cases[] = {
      {"/", source + "/protocol/view/index.html"},
      {"/view/app.js", source + "/protocol/view/app.js"},
      {"/view/three/three.module.js", source + "/protocol/view/node_modules/three/build/three.module.js"},
  };
  for (const auto& c : cases) {
    const auto asset = find_asset(c.url);
    ASSERT_TRUE(asset) << c.url;
    const std::string expected = read_file(c.file);
    ASSERT_FALSE(expected.empty()) << c.file;
    EXPECT_EQ(asset->bytes, expected) << c.url;
  }
}

TEST(ViewAssets, EveryImportOfThePageIsEmbedded) {
  // The page's import map and the modules' relative imports must resolve to
  // embedded files, or the browser would need the network.
  for (const char* url : {"/view/style.css", "/view/ply.js", "/view/format.js", "/view/controls.js", "/view/mesh_worker.js",
                          "/view/three/three.core.js", "/view/three/addons/controls/OrbitControls.js",
                          "/view/three/addons/loaders/PLYLoader.js"})
    EXPECT_TRUE(find_asset(url)) << url;
  EXPECT_EQ(find_asset("/")->content_type, "text/html; charset=utf-8");
  EXPECT_EQ(find_asset("/view/app.js")->content_type, "text/javascript; charset=utf-8");
}

TEST(ViewAssets, NothingElseIsServed) {
  EXPECT_FALSE(find_asset("/view/"));
  EXPECT_FALSE(find_asset("/view/../CMakeLists.txt"));
  EXPECT_FALSE(find_asset("/api/v1/status"));
  EXPECT_FALSE(find_asset(""));
}

}  // namespace
}  // namespace lamina::protocol::view

#include "daemon/crc32.hpp"

#include <string>

#include <gtest/gtest.h>

namespace lamina::daemon {
namespace {

TEST(Crc32, StandardCheckValue) {
  const std::string check = "123456789";
  EXPECT_EQ(crc32(check.data(), check.size()), 0xCBF43926u);
}

TEST(Crc32, KnownVectors) {
  EXPECT_EQ(crc32("", 0), 0u);
  EXPECT_EQ(crc32("a", 1), 0xE8B7BE43u);
  const std::string fox = "The quick brown fox jumps over the lazy dog";
  EXPECT_EQ(crc32(fox.data(), fox.size()), 0x414FA339u);
}

TEST(Crc32, ContinuesAcrossChunks) {
  const std::string text = "123456789";
  for (std::size_t split = 0; split <= text.size(); ++split)
    EXPECT_EQ(crc32(text.data() + split, text.size() - split, crc32(text.data(), split)), 0xCBF43926u);
}

TEST(Crc32, DetectsEverySingleBitFlip) {
  std::string text = "lamina journal record";
  const auto good = crc32(text.data(), text.size());
  for (std::size_t i = 0; i < text.size() * 8; ++i) {
    text[i / 8] ^= static_cast<char>(1 << (i % 8));
    EXPECT_NE(crc32(text.data(), text.size()), good) << "bit " << i;
    text[i / 8] ^= static_cast<char>(1 << (i % 8));
  }
}

}  // namespace
}  // namespace lamina::daemon

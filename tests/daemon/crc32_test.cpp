#include "daemon/crc32.hpp"

#include <cstdint>
#include <string>
#include <vector>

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

// zlib's CRC against the definition the journal format fixes (bit by bit),
// at every length and start offset around its word steps: the journals
// written before zlib computed it still read.
TEST(Crc32, MatchesBitwiseDefinitionAtAnyLengthAndAlignment) {
  auto bitwise = [](const unsigned char* p, std::size_t n) {
    std::uint32_t c = 0xFFFFFFFFu;
    for (std::size_t i = 0; i < n; ++i) {
      c ^= p[i];
      for (int bit = 0; bit < 8; ++bit) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    }
    return c ^ 0xFFFFFFFFu;
  };
  std::vector<unsigned char> data(300);
  std::uint32_t state = 12345;
  for (auto& b : data) b = static_cast<unsigned char>((state = state * 1103515245u + 12345u) >> 24);
  for (std::size_t offset = 0; offset < 8; ++offset)
    for (std::size_t n = 0; n + offset <= data.size(); n += (n < 40 ? 1 : 37))
      EXPECT_EQ(crc32(data.data() + offset, n), bitwise(data.data() + offset, n)) << "offset " << offset << " length " << n;
}

}  // namespace
}  // namespace lamina::daemon

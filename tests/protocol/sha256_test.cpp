#include "protocol/sha256.hpp"

#include <gtest/gtest.h>

namespace lamina::protocol {
namespace {

// FIPS 180-2, appendix B.
TEST(Sha256, MatchesTheFipsVectors) {
  EXPECT_EQ(sha256_hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(sha256_hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(sha256_hex(std::string(1'000'000, 'a')),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
  EXPECT_EQ(sha256_hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
}

TEST(Sha256, FeedingInPiecesGivesTheSameDigest) {
  const std::string text(1000, 'x');
  for (std::size_t split : {0u, 1u, 55u, 56u, 63u, 64u, 65u, 999u}) {
    Sha256 hash;
    hash.update(std::string_view(text).substr(0, split));
    hash.update(std::string_view(text).substr(split));
    const auto digest = hash.finish();
    Sha256 whole;
    whole.update(text);
    EXPECT_EQ(digest, whole.finish()) << "split at " << split;
  }
}

}  // namespace
}  // namespace lamina::protocol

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

TEST(Sha256, TheHexIsTheDigestsBytes) {
  const auto digest = sha256("abc");
  EXPECT_EQ(digest[0], 0xba);
  EXPECT_EQ(digest[31], 0xad);
  // Token hashes in the tokens file are the digest of the token's text,
  // bytes of any value included.
  EXPECT_EQ(sha256_hex(std::string("\0\xff", 2)).size(), 64u);
  EXPECT_NE(sha256_hex(std::string("\0", 1)), sha256_hex(""));
}

}  // namespace
}  // namespace lamina::protocol

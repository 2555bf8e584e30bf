#include "protocol/tokens.hpp"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sys/stat.h>

#include <gtest/gtest.h>

#include "protocol/sha256.hpp"

namespace lamina::protocol {
namespace {

std::filesystem::path temp_file(const std::string& name) {
  auto path = std::filesystem::temp_directory_path() / ("lamina-tokens-" + std::to_string(::getpid()) + "-" + name);
  std::filesystem::remove(path);
  return path;
}

TEST(TokenStore, GivesTheRoleOfAKnownTokenOnly) {
  const TokenStore store = TokenStore::parse("# tokens\n\nviewer " + sha256_hex("look") + "\noperator " +
                                             sha256_hex("move") + "\r\n");
  EXPECT_EQ(store.size(), 2u);
  EXPECT_EQ(store.role_of("look"), Role::viewer);
  EXPECT_EQ(store.role_of("move"), Role::operator_);
  EXPECT_EQ(store.role_of("mov"), std::nullopt);
  EXPECT_EQ(store.role_of(""), std::nullopt);
  EXPECT_EQ(store.role_of(sha256_hex("move")), std::nullopt) << "the hash itself is not a token";
}

TEST(TokenStore, BadLinesNameTheFileAndLine) {
  try {
    TokenStore::parse("viewer " + sha256_hex("a") + "\nadmin " + sha256_hex("b") + "\n", "etc/tokens");
    FAIL() << "no error";
  } catch (const TokensFileError& error) {
    EXPECT_NE(std::string(error.what()).find("etc/tokens:2"), std::string::npos) << error.what();
    EXPECT_NE(std::string(error.what()).find("admin"), std::string::npos);
  }
  EXPECT_THROW(TokenStore::parse("viewer\n"), TokensFileError);
  EXPECT_THROW(TokenStore::parse("viewer abc\n"), TokensFileError);
  EXPECT_THROW(TokenStore::parse("viewer " + std::string(64, 'G') + "\n"), TokensFileError);
  EXPECT_THROW(TokenStore::load("/nonexistent/lamina/tokens"), TokensFileError);
}

TEST(TokenStore, AppendedTokensLoadBackWithTheirRoleAndThePlainTokenIsNotStored) {
  const auto file = temp_file("append");
  const std::string viewer = generate_token();
  const std::string operator_token = generate_token();
  EXPECT_EQ(viewer.size(), 64u);
  EXPECT_NE(viewer, operator_token);
  append_token(file, Role::viewer, viewer);
  {
    std::ofstream out(file, std::ios::app);
    out << "# a comment without a newline";
  }
  append_token(file, Role::operator_, operator_token);
  const TokenStore store = TokenStore::load(file);
  EXPECT_EQ(store.role_of(viewer), Role::viewer);
  EXPECT_EQ(store.role_of(operator_token), Role::operator_);
  std::ifstream in(file);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(text.find(viewer), std::string::npos);
  EXPECT_EQ(text.find(operator_token), std::string::npos);
  struct stat info {};
  ASSERT_EQ(::stat(file.c_str(), &info), 0);
  EXPECT_EQ(info.st_mode & 0777, 0600u);
  std::filesystem::remove(file);
}

}  // namespace
}  // namespace lamina::protocol

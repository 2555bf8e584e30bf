#include "protocol/tokens.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

#include <openssl/crypto.h>
#include <openssl/err.h>
#include <openssl/rand.h>

#include "protocol/sha256.hpp"

namespace lamina::protocol {

namespace {

bool is_lower_hex(std::string_view text) {
  for (char c : text)
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  return true;
}

std::string_view trim(std::string_view text) {
  while (!text.empty() && (text.front() == ' ' || text.front() == '\t' || text.front() == '\r')) text.remove_prefix(1);
  while (!text.empty() && (text.back() == ' ' || text.back() == '\t' || text.back() == '\r')) text.remove_suffix(1);
  return text;
}

/// Two hashes (64 hex digits each) compared in constant time (libcrypto's
/// CRYPTO_memcmp: no early exit on the first differing byte).
bool same_hash(std::string_view a, std::string_view b) {
  return a.size() == b.size() && CRYPTO_memcmp(a.data(), b.data(), a.size()) == 0;
}

}  // namespace

TokenStore TokenStore::parse(std::string_view text, const std::string& source) {
  std::vector<Entry> entries;
  std::size_t line_number = 0;
  while (!text.empty()) {
    ++line_number;
    const std::size_t end = text.find('\n');
    std::string_view line = trim(text.substr(0, end));
    text = end == std::string_view::npos ? std::string_view{} : text.substr(end + 1);
    if (line.empty() || line.front() == '#') continue;
    const std::size_t space = line.find_first_of(" \t");
    const auto fail = [&](const std::string& what) {
      throw TokensFileError(source + ":" + std::to_string(line_number) + ": " + what +
                            " (expected \"<viewer|operator> <sha256 hex>\")");
    };
    if (space == std::string_view::npos) fail("missing the token hash");
    const std::string_view role_text = line.substr(0, space);
    const std::string_view hash = trim(line.substr(space + 1));
    const auto role = parse_role(role_text);
    if (!role) fail("unknown role '" + std::string(role_text) + "'");
    if (hash.size() != 64 || !is_lower_hex(hash)) fail("the hash is not 64 lowercase hex digits");
    entries.push_back({*role, std::string(hash)});
  }
  return TokenStore(std::move(entries));
}

TokenStore TokenStore::load(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw TokensFileError(file.string() + ": cannot open the tokens file: " + std::strerror(errno));
  std::ostringstream text;
  text << in.rdbuf();
  return parse(text.str(), file.string());
}

std::optional<Role> TokenStore::role_of(std::string_view token) const {
  if (token.empty()) return std::nullopt;
  const std::string hash = sha256_hex(token);
  // Visit every entry; remember the strongest match without branching on secrets.
  int operator_match = 0;
  int viewer_match = 0;
  for (const Entry& entry : entries_) {
    const int match = same_hash(hash, entry.sha256_hex) ? 1 : 0;
    operator_match |= match & (entry.role == Role::operator_ ? 1 : 0);
    viewer_match |= match & (entry.role == Role::viewer ? 1 : 0);
  }
  if (operator_match) return Role::operator_;
  if (viewer_match) return Role::viewer;
  return std::nullopt;
}

std::string generate_token() {
  std::array<unsigned char, 32> bytes{};
  if (RAND_bytes(bytes.data(), static_cast<int>(bytes.size())) != 1) {
    char why[256];
    ERR_error_string_n(ERR_get_error(), why, sizeof why);
    throw std::runtime_error(std::string("cannot generate a token: libcrypto's RAND_bytes failed: ") + why);
  }
  static constexpr char k_hex[] = "0123456789abcdef";
  std::string token;
  for (unsigned char byte : bytes) {
    token.push_back(k_hex[byte >> 4]);
    token.push_back(k_hex[byte & 0xf]);
  }
  OPENSSL_cleanse(bytes.data(), bytes.size());
  return token;
}

void append_token(const std::filesystem::path& file, Role role, std::string_view token) {
  const int fd = ::open(file.c_str(), O_RDWR | O_APPEND | O_CREAT | O_CLOEXEC, 0600);
  if (fd < 0) throw TokensFileError(file.string() + ": cannot open for appending: " + std::strerror(errno));
  std::string line = std::string(to_string(role)) + " " + sha256_hex(token) + "\n";
  // Make sure we start on a fresh line if the file does not end with one.
  struct stat info {};
  if (::fstat(fd, &info) == 0 && info.st_size > 0) {
    char last = '\n';
    if (::pread(fd, &last, 1, info.st_size - 1) == 1 && last != '\n') line.insert(line.begin(), '\n');
  }
  const ssize_t written = ::write(fd, line.data(), line.size());
  const bool ok = written == static_cast<ssize_t>(line.size()) && ::fsync(fd) == 0;
  ::close(fd);
  if (!ok) throw TokensFileError(file.string() + ": cannot write the new token");
}

}  // namespace lamina::protocol

#include "sim/pty.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <filesystem>
#include <string>

#include <gtest/gtest.h>

namespace lamina::sim {
namespace {

TEST(Pty, BytesPassUnchangedBetweenLinkAndMaster) {
  const std::string link = std::filesystem::temp_directory_path() / ("lamina-pty-test-" + std::to_string(::getpid()));
  auto pty = Pty::open(link);
  ASSERT_TRUE(pty.ok()) << pty.error().message;
  ASSERT_TRUE(std::filesystem::is_symlink(link));

  const int slave = ::open(link.c_str(), O_RDWR | O_NOCTTY);
  ASSERT_GE(slave, 0);
  const char sent[] = "?\x18\r\n$H\r\n";
  ASSERT_EQ(::write(slave, sent, sizeof sent - 1), static_cast<ssize_t>(sizeof sent - 1));
  char got[32] = {};
  ssize_t n = -1;
  for (int tries = 0; tries < 100 && n <= 0; ++tries) {
    n = ::read(pty->master_fd(), got, sizeof got);
    if (n <= 0) ::usleep(1000);
  }
  EXPECT_EQ(std::string(got, static_cast<std::size_t>(n)), std::string(sent, sizeof sent - 1));
  ::close(slave);
  pty->close();
  EXPECT_FALSE(std::filesystem::exists(std::filesystem::symlink_status(link)));
}

TEST(Pty, ReportsAnUnwritableLink) {
  auto pty = Pty::open("/nonexistent-dir/lamina-tty");
  ASSERT_FALSE(pty.ok());
  EXPECT_NE(pty.error().message.find("/nonexistent-dir/lamina-tty"), std::string::npos);
}

}  // namespace
}  // namespace lamina::sim

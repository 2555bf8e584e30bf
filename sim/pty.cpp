#include "sim/pty.hpp"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <termios.h>
#include <unistd.h>

#include <utility>

#include "drivers/errors.hpp"

namespace lamina::sim {

namespace {
drivers::Error os_error(const std::string& what) {
  return drivers::make_error(drivers::DeviceError::io, what + ": " + std::strerror(errno));
}
}  // namespace

drivers::Result<Pty> Pty::open(const std::string& link_path) {
  const int master = ::posix_openpt(O_RDWR | O_NOCTTY);
  if (master < 0) return os_error("posix_openpt");
  if (::grantpt(master) != 0 || ::unlockpt(master) != 0) {
    auto error = os_error("grantpt/unlockpt");
    ::close(master);
    return error;
  }
  char name[128];
  if (::ptsname_r(master, name, sizeof name) != 0) {
    auto error = os_error("ptsname_r");
    ::close(master);
    return error;
  }
  // Raw mode on the slave side so bytes pass unchanged (0x18, '?' and CR
  // reach the emulator as sent).
  termios tio{};
  if (::tcgetattr(master, &tio) == 0) {
    ::cfmakeraw(&tio);
    ::tcsetattr(master, TCSANOW, &tio);
  }
  const int flags = ::fcntl(master, F_GETFL);
  ::fcntl(master, F_SETFL, flags | O_NONBLOCK);
  ::unlink(link_path.c_str());
  if (::symlink(name, link_path.c_str()) != 0) {
    auto error = os_error("symlink " + link_path + " -> " + name);
    ::close(master);
    return error;
  }
  return Pty(master, name, link_path);
}

Pty::Pty(int master_fd, std::string slave_path, std::string link_path) noexcept
    : master_fd_(master_fd), slave_path_(std::move(slave_path)), link_path_(std::move(link_path)) {}

Pty::Pty(Pty&& other) noexcept
    : master_fd_(std::exchange(other.master_fd_, -1)),
      slave_path_(std::move(other.slave_path_)),
      link_path_(std::exchange(other.link_path_, {})) {}

Pty& Pty::operator=(Pty&& other) noexcept {
  if (this != &other) {
    close();
    master_fd_ = std::exchange(other.master_fd_, -1);
    slave_path_ = std::move(other.slave_path_);
    link_path_ = std::exchange(other.link_path_, {});
  }
  return *this;
}

Pty::~Pty() { close(); }

void Pty::close() noexcept {
  if (master_fd_ >= 0) {
    ::close(master_fd_);
    master_fd_ = -1;
  }
  if (!link_path_.empty()) {
    ::unlink(link_path_.c_str());
    link_path_.clear();
  }
}

}  // namespace lamina::sim

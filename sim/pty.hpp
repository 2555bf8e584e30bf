#pragma once
// A pseudo-terminal for the emulators: the machine talks on the master side;
// the driver opens the slave through a symlink (`lamina-sim --pty LINK`), as
// it would open /dev/ttyUSB0.

#include <string>

#include "drivers/result.hpp"

namespace lamina::sim {

class Pty {
public:
  /// Opens a raw (no echo, no line discipline) pty and points `link_path` at
  /// its slave, replacing a stale link. The master is non-blocking.
  static drivers::Result<Pty> open(const std::string& link_path);

  Pty(Pty&& other) noexcept;
  Pty& operator=(Pty&& other) noexcept;
  Pty(const Pty&) = delete;
  Pty& operator=(const Pty&) = delete;
  ~Pty();  ///< closes the master (the slave sees a hang-up) and removes the link

  int master_fd() const noexcept { return master_fd_; }
  const std::string& slave_path() const noexcept { return slave_path_; }
  const std::string& link_path() const noexcept { return link_path_; }

  /// Close the master and remove the link (a cable pulled); idempotent.
  void close() noexcept;

private:
  Pty(int master_fd, std::string slave_path, std::string link_path) noexcept;
  int master_fd_ = -1;
  std::string slave_path_;
  std::string link_path_;
};

}  // namespace lamina::sim

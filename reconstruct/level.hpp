#pragma once
// A level ready for the skin: cleaned contours, oriented, its forest, and
// its degenerate-case warnings (thin walls).

#include <cstddef>
#include <vector>

#include "reconstruct/contour.hpp"
#include "reconstruct/forest.hpp"
#include "reconstruct/warning.hpp"

namespace lamina::reconstruct {

struct LevelOptions {
  ContourOptions contour;
  double thin_wall_mm = 0.05;  ///< walls closer than this are reported as thin
  /// Round z and every point to the nearest float32 first (what PLY and STL
  /// store). A level whose rounded contours would cross or touch where the
  /// given ones do not is kept as given, with a warning (Level::float_exact).
  bool float_grid = true;
};

struct Level {
  double z = 0;
  std::size_t source_line = 0;
  std::vector<Contour> contours;   ///< oriented: material on the left
  Forest forest;
  ContourRepairs repairs;
  std::vector<Warning> warnings;
  /// Its coordinates are float32 numbers (LevelOptions::float_grid), so the
  /// skin's checks hold for PLY and STL files as written.
  bool float_exact = false;
  std::size_t point_count() const noexcept;
};

/// Cleans, validates, orients and builds the forest; detects thin walls.
Result<Level> prepare_level(const RawLevel& raw, const LevelOptions& options = {});

}  // namespace lamina::reconstruct

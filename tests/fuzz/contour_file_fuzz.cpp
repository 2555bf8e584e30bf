// Fuzzes the contour file parser (DESIGN.md 4.2): any bytes, fed whole and in
// pieces, either parse or are rejected with a line number; never a crash.
// Whatever parses must keep the reader's promises and read back the same
// from what the writer makes of it.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string_view>

#include "reconstruct/contour_file.hpp"

namespace {

using lamina::reconstruct::ContourFileParser;
using lamina::reconstruct::ContourSet;

void check(bool condition) {
  if (!condition) __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);

  ContourFileParser whole;
  const auto fed = whole.parse(text);
  check(fed.consumed <= size);
  check(fed.state == ContourFileParser::State::bad || fed.consumed == size);
  if (fed.state != ContourFileParser::State::bad) whole.finish();
  check(whole.state() != ContourFileParser::State::need_more);

  // The same bytes in uneven pieces (sizes from the data itself) end the same way.
  ContourFileParser pieces;
  std::size_t at = 0, step = 1;
  while (at < size && pieces.state() == ContourFileParser::State::need_more) {
    const std::size_t n = std::min(step, size - at);
    pieces.parse(text.substr(at, n));
    at += n;
    step = 1 + (data[at - 1] % 37);
  }
  if (pieces.state() == ContourFileParser::State::need_more) pieces.finish();
  check(pieces.state() == whole.state());

  if (whole.state() == ContourFileParser::State::bad) {
    check(pieces.problem().line == whole.problem().line);
    check(pieces.problem().message == whole.problem().message);
    check(!whole.problem().message.empty());
    return 0;
  }
  const ContourSet set = whole.take();
  for (const auto& level : set.levels) {
    check(std::isfinite(level.z) && level.source_line > 0);
    for (const auto& contour : level.contours) {
      check(!contour.points.empty() && contour.source_line > level.source_line);
      for (const auto& p : contour.points) check(std::isfinite(p.x) && std::isfinite(p.y));
    }
  }
  const ContourSet back = lamina::reconstruct::parse_contour_file(lamina::reconstruct::encode_contour_file(set));
  check(back.levels.size() == set.levels.size());
  for (std::size_t l = 0; l < set.levels.size(); ++l) {
    check(back.levels[l].z == set.levels[l].z);
    check(back.levels[l].contours.size() == set.levels[l].contours.size());
    for (std::size_t c = 0; c < set.levels[l].contours.size(); ++c)
      check(back.levels[l].contours[c].points == set.levels[l].contours[c].points);
  }
  return 0;
}

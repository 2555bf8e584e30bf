#include "reconstruct/contour_file.hpp"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace lamina::reconstruct {
namespace {

using ::testing::HasSubstr;

constexpr const char* k_good =
    "# a square with a hole, and a triangle above\n"
    "lamina-contours 1\n"
    "\n"
    "level 2.5   # mm\n"
    "contour 4\n"
    "0 0\n"
    "10 0\n"
    "10 10\n"
    "0 10\n"
    "# the hole, clockwise\n"
    "contour 3\n"
    "  2\t2  \n"
    "4 8\n"
    "8 2\n"
    "level -1e-1\n"
    "contour 3\n"
    "-1.5 +2\n"
    "1 2\n"
    "0 3.25e1\n";

void expect_good(const ContourSet& set) {
  ASSERT_EQ(set.levels.size(), 2u);
  const RawLevel& first = set.levels[0];
  EXPECT_EQ(first.z, 2.5);
  EXPECT_EQ(first.source_line, 4u);
  ASSERT_EQ(first.contours.size(), 2u);
  EXPECT_EQ(first.contours[0].source_line, 5u);
  EXPECT_EQ(first.contours[0].points, (std::vector<Point2>{{0, 0}, {10, 0}, {10, 10}, {0, 10}}));
  EXPECT_EQ(first.contours[1].source_line, 11u);
  EXPECT_EQ(first.contours[1].points, (std::vector<Point2>{{2, 2}, {4, 8}, {8, 2}}));
  const RawLevel& second = set.levels[1];
  EXPECT_EQ(second.z, -0.1);
  EXPECT_EQ(second.source_line, 15u);
  ASSERT_EQ(second.contours.size(), 1u);
  EXPECT_EQ(second.contours[0].points, (std::vector<Point2>{{-1.5, 2}, {1, 2}, {0, 32.5}}));
}

TEST(ContourFile, ReadsLevelsContoursAndLines) { expect_good(parse_contour_file(k_good)); }

TEST(ContourFile, AcceptsCrlfAByteOrderMarkAndNoFinalNewline) {
  std::string crlf;
  for (const char* c = k_good; *c; ++c) {
    if (*c == '\n') crlf += '\r';
    crlf += *c;
  }
  expect_good(parse_contour_file(crlf));
  expect_good(parse_contour_file("\xEF\xBB\xBF" + std::string(k_good)));
  std::string unterminated = k_good;
  unterminated.pop_back();
  expect_good(parse_contour_file(unterminated));
}

TEST(ContourFile, ByteByByteGivesTheSameResult) {
  ContourFileParser parser;
  const std::string_view text = k_good;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const auto result = parser.parse(text.substr(i, 1));
    ASSERT_EQ(result.state, ContourFileParser::State::need_more) << "at byte " << i;
    ASSERT_EQ(result.consumed, 1u);
  }
  EXPECT_EQ(parser.finish().state, ContourFileParser::State::complete);
  expect_good(parser.take());
}

TEST(ContourFile, EmptyLevelsAndAHeaderAloneAreValid) {
  EXPECT_TRUE(parse_contour_file("lamina-contours 1\n").levels.empty());
  const ContourSet set = parse_contour_file("lamina-contours 1\nlevel 1\nlevel 2\n");
  ASSERT_EQ(set.levels.size(), 2u);
  EXPECT_TRUE(set.levels[1].contours.empty());
}

/// Parses `text`, expects an error on `line` whose message contains `fragment`.
void expect_bad(const std::string& text, std::size_t line, const std::string& fragment) {
  SCOPED_TRACE(text);
  try {
    parse_contour_file(text);
    ADD_FAILURE() << "accepted";
  } catch (const ContourFileError& e) {
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_THAT(e.what(), HasSubstr("line " + std::to_string(line) + ": ")) << e.what();
    EXPECT_THAT(e.what(), HasSubstr(fragment));
  }
}

const std::string k_head = "lamina-contours 1\nlevel 0\ncontour 3\n";  // lines 1-3: points start at line 4

TEST(ContourFileErrors, BadHeader) {
  expect_bad("", 0, "no 'lamina-contours 1' header");
  expect_bad("# only a comment\n\n", 2, "no 'lamina-contours 1' header");
  expect_bad("level 1\n", 1, "expected the header 'lamina-contours 1', found 'level 1'");
  expect_bad("\n# c\nlamina-contours 2\n", 3, "unsupported version '2'");
  expect_bad("lamina-contours\n", 1, "needs a version");
  expect_bad("lamina-contours 1 x\n", 1, "unexpected 'x' after the header");
  expect_bad("lamina-contours 1\nlamina-contours 1\n", 2, "a second header");
}

TEST(ContourFileErrors, WrongCounts) {
  expect_bad(k_head + "0 0\n1 0\nlevel 1\n", 6, "declares 3 points, but only 2 come before this 'level'");
  expect_bad(k_head + "0 0\ncontour 3\n", 5, "declares 3 points, but only 1");
  expect_bad(k_head + "0 0\n1 0\n0 1\n5 5\n", 7, "a point outside any contour: the contour of line 3 has its 3 points");
  expect_bad("lamina-contours 1\nlevel 0\n1 2\n", 3, "a point outside any contour");
  expect_bad("lamina-contours 1\n1 2\n", 2, "a point outside any contour");
  expect_bad("lamina-contours 1\ncontour 3\n", 2, "'contour' before any 'level <z>'");
  expect_bad("lamina-contours 1\nlevel 0\ncontour 0\n", 3, "a contour needs points");
  expect_bad("lamina-contours 1\nlevel 0\ncontour -3\n", 3, "bad point count '-3'");
  expect_bad("lamina-contours 1\nlevel 0\ncontour 2.5\n", 3, "bad point count '2.5'");
  expect_bad("lamina-contours 1\nlevel 0\ncontour 99999999999999999999999\n", 3, "bad point count");
  expect_bad("lamina-contours 1\nlevel 0\ncontour 1000000000\n", 3, "more than the 100000000");
  expect_bad("lamina-contours 1\nlevel 0\ncontour\n", 3, "needs its point count");
}

TEST(ContourFileErrors, NumbersMustBeFiniteNumbers) {
  expect_bad(k_head + "0 0\nabc 1\n", 5, "bad x coordinate 'abc'");
  expect_bad(k_head + "0 0\n1 1,5\n", 5, "bad y coordinate '1,5'");
  expect_bad(k_head + "nan 0\n", 4, "x coordinate 'nan' is not a finite number");
  expect_bad(k_head + "0 -inf\n", 4, "y coordinate '-inf' is not a finite number");
  expect_bad(k_head + "0 1e999\n", 4, "out of the range");
  expect_bad(k_head + "0x10 1\n", 4, "bad x coordinate");
  expect_bad(k_head + "7\n", 4, "expected a point '<x> <y>', found '7'");
  expect_bad("lamina-contours 1\nlevel\n", 2, "'level' needs its height");
  expect_bad("lamina-contours 1\nlevel five\n", 2, "bad level height 'five'");
  expect_bad("lamina-contours 1\nlevel inf\n", 2, "level height 'inf' is not a finite number");
}

TEST(ContourFileErrors, DuplicateHeightsNameBothLines) {
  expect_bad("lamina-contours 1\nlevel 1\nlevel 2\nlevel 1.0\n", 4, "repeats the level of line 2");
  expect_bad("lamina-contours 1\nlevel 0\nlevel -0\n", 3, "repeats the level of line 2");
}

TEST(ContourFileErrors, TrailingGarbage) {
  expect_bad(k_head + "0 0 0\n", 4, "unexpected '0' after the point");
  expect_bad("lamina-contours 1\nlevel 1 mm\n", 2, "unexpected 'mm' after 'level <z>'");
  expect_bad("lamina-contours 1\nlevel 1\ncontour 3 points\n", 3, "unexpected 'points'");
  expect_bad("lamina-contours 1\nlevel 1\nlevels 2\n", 3, "expected 'level <z>' or 'contour <n>', found 'levels 2'");
  expect_bad(k_head + "0 0\n1 0\n0 1\n\x01\x02garbage\n", 7, "found '\\x01\\x02garbage'");
  expect_bad(k_head + "1 2\r3 4\n", 4, "bad y coordinate '2\\x0d3'");  // a lone CR is not a line end
}

TEST(ContourFileErrors, TruncatedFile) {
  expect_bad(k_head + "0 0\n", 4, "ends inside the contour of line 3: it declares 3 points, 1 given");
  expect_bad(k_head, 3, "0 given");
}

TEST(ContourFileErrors, OverlongLine) {
  expect_bad(k_head + std::string(5000, '1') + " 2\n", 4, "line longer than 4096");
  // The same without a newline: caught while buffering, not after.
  ContourFileParser parser;
  EXPECT_EQ(parser.parse("lamina-contours 1\n").state, ContourFileParser::State::need_more);
  const std::string chunk(3000, ' ');
  EXPECT_EQ(parser.parse(chunk).state, ContourFileParser::State::need_more);
  EXPECT_EQ(parser.parse(chunk).state, ContourFileParser::State::bad);
  EXPECT_EQ(parser.problem().line, 2u);
}

TEST(ContourFileParser, StaysBadAndSaysWhatItConsumed) {
  ContourFileParser parser;
  const std::string text = "lamina-contours 1\nbogus\nlevel 1\n";
  const auto result = parser.parse(text);
  EXPECT_EQ(result.state, ContourFileParser::State::bad);
  EXPECT_EQ(result.consumed, std::string("lamina-contours 1\nbogus\n").size());
  EXPECT_EQ(parser.parse("level 2\n").consumed, 0u);
  EXPECT_EQ(parser.finish().state, ContourFileParser::State::bad);
  EXPECT_EQ(parser.problem().line, 2u);
  EXPECT_EQ(to_string(parser.problem()), "line 2: expected 'level <z>' or 'contour <n>', found 'bogus'");
}

TEST(ContourFileWriter, RoundTripsExactly) {
  ContourSet set;
  set.levels.push_back({0.1 + 0.2, {{{{1.0 / 3, -2.0 / 7}, {1e-300, 123456.789}, {150.0000001, -0.0}}, 0}}, 0});
  set.levels.push_back({-7, {}, 0});
  set.levels.push_back({std::nextafter(0.1 + 0.2, 1.0), {{{{0, 0}, {1, 0}, {0, 1}}, 0}, {{{5, 5}, {6, 5}, {5, 6}, {7, 7}}, 0}}, 0});
  const ContourSet back = parse_contour_file(encode_contour_file(set));
  ASSERT_EQ(back.levels.size(), set.levels.size());
  for (std::size_t l = 0; l < set.levels.size(); ++l) {
    EXPECT_EQ(back.levels[l].z, set.levels[l].z);
    ASSERT_EQ(back.levels[l].contours.size(), set.levels[l].contours.size());
    for (std::size_t c = 0; c < set.levels[l].contours.size(); ++c)
      EXPECT_EQ(back.levels[l].contours[c].points, set.levels[l].contours[c].points);
  }
  EXPECT_EQ(back.levels[2].contours[1].source_line, 13u);
}

TEST(ContourFileWriter, RefusesWhatTheReaderWouldReject) {
  ContourSet set;
  set.levels.push_back({1, {{{{0, 0}, {1, 0}, {0, std::numeric_limits<double>::quiet_NaN()}}, 0}}, 0});
  EXPECT_THROW(encode_contour_file(set), std::invalid_argument);
  set.levels[0].contours[0].points[2].y = 1;
  EXPECT_NO_THROW(encode_contour_file(set));
  set.levels.push_back({1, {}, 0});
  EXPECT_THROW(encode_contour_file(set), std::invalid_argument);
  set.levels[1].z = 2;
  set.levels[1].contours.push_back({});
  EXPECT_THROW(encode_contour_file(set), std::invalid_argument);
}

TEST(ContourFileIo, FileErrorsNameTheFileAndLine) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("lamina_contour_file_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()));
  std::filesystem::create_directories(dir);
  const auto bad = dir / "bad.contours";
  std::ofstream(bad) << k_head << "0 0\n1 x\n";
  try {
    read_contour_file(bad);
    ADD_FAILURE() << "accepted";
  } catch (const ContourFileError& e) {
    EXPECT_THAT(e.what(), HasSubstr(bad.string() + ":5: bad y coordinate 'x'"));
    EXPECT_EQ(e.line(), 5u);
  }
  EXPECT_THROW(read_contour_file(dir / "missing.contours"), ContourFileError);
  // A file larger than the reader's buffer, written and read back.
  ContourSet big;
  RawLevel level{3, {}, 0};
  RawContour contour;
  for (int i = 0; i < 20000; ++i)
    contour.points.push_back({std::cos(i * 1e-3) * 50.123456789, std::sin(i * 1e-3) * 50.123456789});
  level.contours.push_back(contour);
  big.levels.push_back(level);
  write_contour_file(big, dir / "big.contours");
  EXPECT_EQ(read_contour_file(dir / "big.contours").levels.at(0).contours.at(0).points, contour.points);
  EXPECT_THROW(write_contour_file(big, dir / "no" / "dir" / "x.contours"), ContourFileError);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace lamina::reconstruct

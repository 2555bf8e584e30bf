#include "drivers/ippdme_parser.hpp"

#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace lamina::drivers::ippdme {
namespace {

struct Parsed {
  std::vector<Response> responses;
  std::vector<std::string> bad;  ///< bad_reason() of each bad line
};

/// Feeds `input` in chunks of `chunk` bytes, as a socket would deliver it.
Parsed feed(const std::string& input, std::size_t chunk) {
  ResponseParser parser;
  Parsed out;
  for (std::size_t at = 0; at < input.size(); at += chunk) {
    const char* p = input.data() + at;
    const char* end = input.data() + std::min(input.size(), at + chunk);
    while (p != end) {
      Response r;
      const auto result = parser.parse(p, end, r);
      EXPECT_GT(result.consumed, 0u);
      EXPECT_LE(result.consumed, static_cast<std::size_t>(end - p));
      p += result.consumed;
      if (result.status == ParseStatus::complete) out.responses.push_back(r);
      if (result.status == ParseStatus::bad) out.bad.push_back(parser.bad_reason());
    }
  }
  return out;
}

TEST(IppdmeParser, ParsesASessionWhateverTheChunkingAndLineEnds) {
  const std::string lines[] = {
      "00001 &",
      "00001 %",
      "00003 # DMEVersion(\"1.4.3\")",
      "00007 # X(150.0012), Y(124.0003), Z(30.0000), IJK(0.0, -1.0, 0.0), ER(1.0)",
      "00007 ! Error(1, 0504, \"SetProp\", \"Argument out of range\")",
      "E0000 ! Error(3, 0008, StartSession, Protocol error, two commands)",
      "E0001 %",
      "00012 ! Error(2,1006,\"PtMeas\",\"Surface not found\")",
  };
  for (const std::string eol : {"\r\n", "\n", "\r"}) {
    std::string session;
    for (const auto& l : lines) session += l + eol;
    for (std::size_t chunk : {1u, 2u, 5u, 64u, 4096u}) {
      const auto parsed = feed(session, chunk);
      ASSERT_TRUE(parsed.bad.empty()) << "chunk " << chunk << ": " << parsed.bad.front();
      ASSERT_EQ(parsed.responses.size(), 8u) << "chunk " << chunk;
      const auto& r = parsed.responses;
      EXPECT_EQ(r[0].tag, (Tag{false, 1}));
      EXPECT_EQ(r[0].marker, Marker::ack);
      EXPECT_EQ(r[1].marker, Marker::done);
      EXPECT_EQ(r[2].marker, Marker::data);
      EXPECT_EQ(parse_dme_version(r[2].data), "1.4.3");
      auto point = parse_point(r[3].data);
      ASSERT_TRUE(point);
      EXPECT_EQ(point->centre, (Vec3{150.0012, 124.0003, 30}));
      EXPECT_EQ(point->normal, (Vec3{0, -1, 0}));
      EXPECT_EQ(point->radius, 1.0);
      EXPECT_EQ(r[4].marker, Marker::error);
      EXPECT_EQ(r[4].error.severity, 1);
      EXPECT_EQ(r[4].error.code, 504);
      EXPECT_EQ(r[4].error.method, "SetProp");
      EXPECT_EQ(r[4].error.text, "Argument out of range");
      // The server's own tag, and unquoted strings whose text holds a comma.
      EXPECT_EQ(r[5].tag, (Tag{true, 0}));
      EXPECT_EQ(r[5].error.severity, 3);
      EXPECT_EQ(r[5].error.code, 8);
      EXPECT_EQ(r[5].error.method, "StartSession");
      EXPECT_EQ(r[5].error.text, "Protocol error, two commands");
      EXPECT_EQ(r[6].tag, (Tag{true, 1}));
      EXPECT_EQ(r[7].error.code, 1006);
      EXPECT_EQ(r[7].error.text, "Surface not found");
    }
  }
}

TEST(IppdmeParser, ReadsAPointsFieldsByNameInAnyOrder) {
  auto p = parse_point("IJK(0, 0, 2), ER(0.5), Z(3), Q(7), Y(-2.5e1), X(+1)");
  ASSERT_TRUE(p);
  EXPECT_EQ(p->centre, (Vec3{1, -25, 3}));
  EXPECT_EQ(p->normal, (Vec3{0, 0, 1}));  // normalised
  EXPECT_EQ(p->radius, 0.5);
  auto bare = parse_point("X(1),Y(2),Z(3)");
  ASSERT_TRUE(bare);
  EXPECT_FALSE(bare->normal);
  EXPECT_FALSE(bare->radius);
  std::string why;
  EXPECT_FALSE(parse_point("X(1),Y(2)", &why));
  EXPECT_NE(why.find("Z()"), std::string::npos) << why;
  EXPECT_FALSE(parse_point("X(1),Y(2),Z(3),IJK(0,0,0)", &why));
  EXPECT_NE(why.find("norm"), std::string::npos) << why;
  // Components too small or too large to square still give a unit IJK.
  for (const char* text : {"X(1),Y(2),Z(3),IJK(1e-160,1e-160,0)", "X(1),Y(2),Z(3),IJK(3e-320,0,4e-320)",
                           "X(1),Y(2),Z(3),IJK(1e300,1e300,1e300)"}) {
    auto tiny = parse_point(text);
    ASSERT_TRUE(tiny) << text;
    const Vec3 n = *tiny->normal;
    EXPECT_NEAR(std::sqrt(n.x * n.x + n.y * n.y + n.z * n.z), 1.0, 1e-12) << text;
  }
  EXPECT_FALSE(parse_point("X(1),Y(2),Z(3),IJK(0,1)"));
  EXPECT_FALSE(parse_point("X(1,2),Y(2),Z(3)"));
  EXPECT_FALSE(parse_point("X(a),Y(2),Z(3)"));
}

TEST(IppdmeParser, ScanLinesAreBareNumbersInWholePoints) {
  auto v = parse_scan_numbers("1.5,2,3,0,0,1, 4,5,6,1,0,0", 6);
  ASSERT_TRUE(v);
  EXPECT_EQ(v->size(), 12u);
  EXPECT_DOUBLE_EQ((*v)[6], 4);
  std::string why;
  EXPECT_FALSE(parse_scan_numbers("1,2,3,4,5", 6, &why));
  EXPECT_NE(why.find("5 numbers"), std::string::npos) << why;
  EXPECT_FALSE(parse_scan_numbers("X(1),2,3,4,5,6", 6));
  EXPECT_FALSE(parse_scan_numbers("", 6));
}

TEST(IppdmeParser, RefusesWhatIsNotAServerLine) {
  const std::string cases[] = {
      "garbage",                        // no tag
      "0001 &",                         // four digits
      "000012 &",                       // six
      "00000 &",                        // no such tag
      "E12345 %",                       // E and five
      "00001",                          // no marker
      "00001 ?",                        // unknown marker
      "00001 & more",                   // data after &
      "00001 ! Error(2)",               // no number
      "00001 ! Error(12, 0006)",        // severity
      "00001 ! Error(2, 12345, \"x\")", // number
      "00001 ! Warning(1, 0504)",
      "00001 ! Error(2, 0006",
      "00001 # X(1)\x01",               // outside ASCII 32-126
  };
  for (const auto& line : cases) {
    std::string why;
    EXPECT_FALSE(parse_response_line(line, &why)) << line;
    EXPECT_FALSE(why.empty()) << line;
  }
  // A bad line is consumed whole; the next one parses.
  const auto parsed = feed("yes garbage\r\n00001 &\r\n", 3);
  ASSERT_EQ(parsed.bad.size(), 1u);
  ASSERT_EQ(parsed.responses.size(), 1u);
  EXPECT_EQ(parsed.responses[0].marker, Marker::ack);
}

TEST(IppdmeParser, AnOverlongLineIsBadAndTheStreamGoesOn) {
  std::string input = "00001 # " + std::string(k_max_line_length + 10, '1') + "\r\n00002 %\r\n";
  const auto parsed = feed(input, 4096);
  ASSERT_EQ(parsed.bad.size(), 1u);
  EXPECT_NE(parsed.bad[0].find("longer"), std::string::npos);
  ASSERT_EQ(parsed.responses.size(), 1u);
  EXPECT_EQ(parsed.responses[0].tag, (Tag{false, 2}));
  // At the limit it still parses.
  const std::string data(k_max_line_length - 8, '2');
  const auto fits = feed("00003 # " + data + "\n", 1000);
  ASSERT_EQ(fits.bad.size(), 0u);
  ASSERT_EQ(fits.responses.size(), 1u);
  EXPECT_EQ(fits.responses[0].data, data);
}

TEST(IppdmeParser, ElementsNestAndRefuseBrokenSyntax) {
  auto e = parse_elements("Tool.PtMeasPar.Approach(2.5), \"a, b\", Word, -1e-3, F(G(H()))");
  ASSERT_TRUE(e);
  ASSERT_EQ(e->size(), 5u);
  EXPECT_EQ((*e)[0].kind, Element::Kind::call);
  EXPECT_EQ((*e)[0].text, "Tool.PtMeasPar.Approach");
  EXPECT_DOUBLE_EQ((*e)[0].args.at(0).number, 2.5);
  EXPECT_EQ((*e)[1].kind, Element::Kind::string);
  EXPECT_EQ((*e)[1].text, "a, b");
  EXPECT_EQ((*e)[2].kind, Element::Kind::word);
  EXPECT_DOUBLE_EQ((*e)[3].number, -0.001);
  EXPECT_EQ((*e)[4].args.at(0).args.at(0).text, "H");
  for (const char* bad : {"X(1", "X(1))", "\"open", "1,,2", "1.2.3", "--1", "+-1", "1e999", "X(1) Y(2)", "@"}) {
    std::string why;
    EXPECT_FALSE(parse_elements(bad, &why)) << bad;
    EXPECT_FALSE(why.empty()) << bad;
  }
  std::string deep;
  for (int i = 0; i < 40; ++i) deep += "A(";
  deep += std::string(40, ')');
  EXPECT_FALSE(parse_elements(deep));
}

TEST(IppdmeParser, CommandLinesAsTheEmulatorReadsThem) {
  auto c = parse_command("00007 PtMeas(X(150),Y(125),Z(30),IJK(0,-1,0))");
  ASSERT_TRUE(c);
  EXPECT_EQ(c->tag, (Tag{false, 7}));
  EXPECT_EQ(c->name, "PtMeas");
  ASSERT_EQ(c->args.size(), 4u);
  EXPECT_EQ(numbers_of(*find_call(c->args, "IJK")), (std::vector<double>{0, -1, 0}));
  auto abort = parse_command("E0001 AbortE()");
  ASSERT_TRUE(abort);
  EXPECT_TRUE(abort->tag.event);
  EXPECT_FALSE(parse_command("PtMeas()"));
  EXPECT_FALSE(parse_command("00001 A() B()"));
  EXPECT_FALSE(parse_command("00001 Word"));
}

TEST(IppdmeParser, NumbersAreWrittenShortAndExact) {
  EXPECT_EQ(format_number(150), "150");
  EXPECT_EQ(format_number(-0.5), "-0.5");
  EXPECT_EQ(format_number(124.0003), "124.0003");
  EXPECT_EQ(format_number(-0.0), "0");
  EXPECT_EQ(format_number(1e-7), "1.000000000e-07");
  for (double v : {0.1, 12.345678, -299.999999, 1e-5, 123456.5}) {
    double back = 0;
    auto e = parse_elements(format_number(v));
    ASSERT_TRUE(e) << v;
    back = (*e)[0].number;
    EXPECT_NEAR(back, v, 1e-6 * std::max(1.0, std::abs(v)));
  }
}

TEST(IppdmeParser, KnowsTheErrorsLaminaMeets) {
  EXPECT_STREQ(error_meaning(1006), "Surface not found");
  EXPECT_EQ(default_severity(1006), 2);
  EXPECT_EQ(default_severity(504), 1);
  EXPECT_EQ(default_severity(8), 3);
  EXPECT_EQ(error_meaning(4242), nullptr);
  EXPECT_EQ(default_severity(4242), -1);
  EXPECT_EQ((Tag{false, 7}).text(), "00007");
  EXPECT_EQ((Tag{true, 0}).text(), "E0000");
}

}  // namespace
}  // namespace lamina::drivers::ippdme

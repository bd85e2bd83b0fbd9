// Escaping, base64 and ticks of the report's SVG/HTML helpers (reports/svg_plot.h,
// reports/html_report.h). Golden values: RFC 4648 §10 test vectors; the XML entities.
#include <gtest/gtest.h>

#include <limits>

#include "reports/html_report.h"
#include "reports/svg_plot.h"

namespace tracemet::reports {
namespace {

TEST(SvgPlot, EscapesEveryMarkupCharacter) {
  EXPECT_EQ(escape_xml("<script>alert(1)</script>"), "&lt;script&gt;alert(1)&lt;/script&gt;");
  EXPECT_EQ(escape_xml("\"><img src=x onerror=alert(1)>"),
            "&quot;&gt;&lt;img src=x onerror=alert(1)&gt;");
  EXPECT_EQ(escape_xml("a & b 'c'"), "a &amp; b &#39;c&#39;");
}

TEST(SvgPlot, LabelsInsideFiguresAreEscaped) {
  SvgPlotOptions o;
  o.title = "<b>t</b>";
  o.x_label = "x<y";
  const std::string svg = svg_plot({{SvgSeries::Kind::kLine, {0, 1}, {0, 1}, "#000", "<l>"}}, o);
  EXPECT_EQ(svg.find("<b>"), std::string::npos);
  EXPECT_EQ(svg.find("<l>"), std::string::npos);
  EXPECT_NE(svg.find("&lt;b&gt;t&lt;/b&gt;"), std::string::npos);
  EXPECT_NE(svg.find("x&lt;y"), std::string::npos);
  const std::string bars = svg_bar_chart({{"<in>", 50.0, "50 %"}}, "%", o);
  EXPECT_EQ(bars.find("<in>"), std::string::npos);
}

TEST(SvgPlot, Base64MatchesRfc4648Vectors) {
  EXPECT_EQ(base64(""), "");
  EXPECT_EQ(base64("f"), "Zg==");
  EXPECT_EQ(base64("fo"), "Zm8=");
  EXPECT_EQ(base64("foo"), "Zm9v");
  EXPECT_EQ(base64("foob"), "Zm9vYg==");
  EXPECT_EQ(base64("fooba"), "Zm9vYmE=");
  EXPECT_EQ(base64("foobar"), "Zm9vYmFy");
  EXPECT_EQ(base64(std::string("\xff\x00\x80", 3)), "/wCA");
}

TEST(SvgPlot, NiceTicksCoverTheRangeInSteps125) {
  const auto t = nice_ticks(0.0, 470.0, 6);
  ASSERT_GE(t.size(), 4u);
  EXPECT_EQ(t.front(), 0.0);
  const double step = t[1] - t[0];
  EXPECT_DOUBLE_EQ(step, 100.0);
  for (std::size_t i = 1; i < t.size(); ++i) EXPECT_NEAR(t[i] - t[i - 1], step, 1e-9);
  EXPECT_LE(t.back(), 470.0);
  // A zero-width range is widened, not a division by zero.
  EXPECT_FALSE(nice_ticks(5.0, 5.0).empty());
}

TEST(SvgPlot, NonFiniteValuesAreSkipped) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::string svg =
      svg_plot({{SvgSeries::Kind::kPoints, {0, nan, 2}, {0, 1, nan}, "#000", "p"}}, {});
  EXPECT_EQ(svg.find("nan"), std::string::npos);
  EXPECT_EQ(svg.find("inf"), std::string::npos);
}

}  // namespace
}  // namespace tracemet::reports

// Tests for the SVG line plot writer: well-formed output (checked by a tiny tag parser),
// escaped text, one polyline point per data point, everything inside the plot area, broken
// lines at NaN, tick labels, locale independence and the errors.
// Thread-safety: single-threaded (the locale tests change the global locale and restore it).
#include "lib/eval/svg_plot.h"

#include <clocale>
#include <cmath>
#include <limits>
#include <locale>
#include <regex>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace hs {
namespace {

// Checks that `xml` is a sequence of balanced tags with quoted attributes and valid entity
// references; returns "" or what is wrong. Enough for what RenderSvg writes.
std::string CheckWellFormed(const std::string& xml) {
  auto check_entities = [](std::string_view text) -> std::string {
    for (size_t i = 0; i < text.size(); ++i) {
      if (text[i] == '<') return "raw '<' in text";
      if (text[i] != '&') continue;
      bool ok = false;
      for (std::string_view entity : {"&amp;", "&lt;", "&gt;", "&quot;", "&apos;"}) {
        ok = ok || text.substr(i, entity.size()) == entity;
      }
      if (!ok) return "bad entity at '" + std::string(text.substr(i, 8)) + "'";
    }
    return "";
  };
  std::vector<std::string> open;
  size_t pos = 0;
  if (xml.rfind("<?xml", 0) == 0) pos = xml.find("?>") + 2;
  while (pos < xml.size()) {
    const size_t lt = xml.find('<', pos);
    const size_t text_end = lt == std::string::npos ? xml.size() : lt;
    const std::string text_error =
        check_entities(std::string_view(xml).substr(pos, text_end - pos));
    if (!text_error.empty()) return text_error;
    if (lt == std::string::npos) break;
    // Find the tag's end, skipping quoted attribute values.
    size_t end = lt + 1;
    char quote = 0;
    for (; end < xml.size(); ++end) {
      if (quote) {
        if (xml[end] == quote) quote = 0;
        else if (xml[end] == '<') return "raw '<' in an attribute";
      } else if (xml[end] == '"' || xml[end] == '\'') {
        quote = xml[end];
      } else if (xml[end] == '>') {
        break;
      }
    }
    if (end >= xml.size()) return "unterminated tag";
    const std::string tag = xml.substr(lt + 1, end - lt - 1);
    const std::string entity_error = check_entities(tag);
    if (!entity_error.empty()) return entity_error + " in tag <" + tag + ">";
    if (tag.empty()) return "empty tag";
    if (tag[0] == '/') {
      const std::string name = tag.substr(1);
      if (open.empty() || open.back() != name) return "unbalanced </" + name + ">";
      open.pop_back();
    } else if (tag.back() != '/') {
      open.push_back(tag.substr(0, tag.find_first_of(" \t\n")));
    }
    pos = end + 1;
  }
  if (!open.empty()) return "unclosed <" + open.back() + ">";
  return "";
}

double Attribute(const std::string& element, const std::string& name) {
  const std::regex re(" " + name + "=\"([^\"]*)\"");
  std::smatch match;
  if (!std::regex_search(element, match, re)) return std::numeric_limits<double>::quiet_NaN();
  return std::stod(match[1]);
}

// Every element of the form <tag ... class="cls" .../>.
std::vector<std::string> Elements(const std::string& svg, const std::string& tag,
                                  const std::string& cls) {
  std::vector<std::string> out;
  const std::regex re("<" + tag + " class=\"" + cls + "\"[^>]*>");
  for (auto it = std::sregex_iterator(svg.begin(), svg.end(), re); it != std::sregex_iterator();
       ++it) {
    out.push_back(it->str());
  }
  return out;
}

std::vector<std::pair<double, double>> PolylinePoints(const std::string& polyline) {
  std::smatch match;
  EXPECT_TRUE(std::regex_search(polyline, match, std::regex("points=\"([^\"]*)\"")));
  std::vector<std::pair<double, double>> points;
  const std::string list = match[1];
  const std::regex point_re("(-?[0-9.]+),(-?[0-9.]+)");
  for (auto it = std::sregex_iterator(list.begin(), list.end(), point_re);
       it != std::sregex_iterator(); ++it) {
    points.emplace_back(std::stod((*it)[1]), std::stod((*it)[2]));
  }
  return points;
}

LinePlot RecallPlot() {
  LinePlot plot;
  plot.title = "Base recall vs K (NYUv2 <test> & \"val\")";
  plot.x_label = "K (candidates per frame)";
  plot.y_label = "recall";
  LinePlot::Series ours;
  ours.name = "ours <CPMC>";
  for (int k = 1; k <= 50; ++k) {
    ours.x.push_back(k);
    ours.y.push_back(1.0 - std::exp(-k / 12.0));
  }
  LinePlot::Series baseline = ours;
  baseline.name = "baseline";
  baseline.dashed = true;
  for (double& y : baseline.y) y *= 0.8;
  LinePlot::Series paper;
  paper.name = "Lin et al. 2013 (published)";
  paper.x = {1, 10, 50};
  paper.y = {0.1, 0.55, 0.83};
  paper.markers_only = true;
  plot.series = {ours, baseline, paper};
  return plot;
}

TEST(SvgPlotTest, OutputIsWellFormedAndEscaped) {
  const auto svg = RenderSvg(RecallPlot());
  ASSERT_TRUE(svg.ok()) << svg.status().ToString();
  EXPECT_EQ(CheckWellFormed(*svg), "") << *svg;
  EXPECT_EQ(svg->rfind("<?xml", 0), 0u);
  EXPECT_NE(svg->find("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"640\" height=\"420\""),
            std::string::npos);
  EXPECT_NE(svg->find("ours &lt;CPMC&gt;"), std::string::npos);
  EXPECT_EQ(svg->find("ours <CPMC>"), std::string::npos);
  EXPECT_NE(svg->find("NYUv2 &lt;test&gt; &amp; &quot;val&quot;"), std::string::npos);
  EXPECT_NE(svg->find(">baseline</text>"), std::string::npos);
  EXPECT_NE(svg->find(">Lin et al. 2013 (published)</text>"), std::string::npos);
  EXPECT_NE(svg->find("stroke-dasharray"), std::string::npos);
  // Deterministic.
  EXPECT_EQ(*svg, *RenderSvg(RecallPlot()));
  // Control characters do not break the document.
  LinePlot odd = RecallPlot();
  odd.series[0].name = std::string("bell\x07 & 'quote'");
  const auto odd_svg = RenderSvg(odd);
  ASSERT_TRUE(odd_svg.ok());
  EXPECT_EQ(CheckWellFormed(*odd_svg), "");
  EXPECT_NE(odd_svg->find("bell? &amp; &apos;quote&apos;"), std::string::npos);
}

TEST(SvgPlotTest, PolylineHasOnePointPerDataPointInsideThePlotArea) {
  const LinePlot plot = RecallPlot();
  for (const auto& [w, h] : {std::pair{640, 420}, std::pair{300, 200}, std::pair{1200, 900}}) {
    const auto svg = RenderSvg(plot, w, h);
    ASSERT_TRUE(svg.ok());
    const auto area = Elements(*svg, "rect", "plot-area");
    ASSERT_EQ(area.size(), 1u);
    const double x0 = Attribute(area[0], "x"), y0 = Attribute(area[0], "y");
    const double x1 = x0 + Attribute(area[0], "width"), y1 = y0 + Attribute(area[0], "height");
    EXPECT_GT(x0, 0);
    EXPECT_LE(x1, w);
    EXPECT_LE(y1, h);
    for (int s = 0; s < 2; ++s) {
      const auto lines = Elements(*svg, "polyline", "series-" + std::to_string(s));
      ASSERT_EQ(lines.size(), 1u) << "series " << s;
      const auto points = PolylinePoints(lines[0]);
      EXPECT_EQ(points.size(), plot.series[s].x.size());
      for (const auto& [x, y] : points) {
        EXPECT_GE(x, x0 - 1e-9);
        EXPECT_LE(x, x1 + 1e-9);
        EXPECT_GE(y, y0 - 1e-9);
        EXPECT_LE(y, y1 + 1e-9);
      }
      // x increases with the data; larger y is higher up (smaller pixel y).
      EXPECT_LT(points.front().first, points.back().first);
      EXPECT_GT(points.front().second, points.back().second);
    }
    // The reference values: markers and no line.
    EXPECT_TRUE(Elements(*svg, "polyline", "series-2").empty());
    const auto markers = Elements(*svg, "circle", "marker-2");
    ASSERT_EQ(markers.size(), 3u);
    for (const auto& marker : markers) {
      EXPECT_GE(Attribute(marker, "cx"), x0);
      EXPECT_LE(Attribute(marker, "cx"), x1);
      EXPECT_GE(Attribute(marker, "cy"), y0);
      EXPECT_LE(Attribute(marker, "cy"), y1);
    }
  }
}

TEST(SvgPlotTest, FixedRangeMapsEndsToTheFrame) {
  LinePlot plot;
  plot.x_min = 0;
  plot.x_max = 10;
  plot.y_min = 0;
  plot.y_max = 1;
  plot.series.push_back({.name = "diagonal", .x = {0, 10}, .y = {0, 1}});
  const auto svg = RenderSvg(plot);
  ASSERT_TRUE(svg.ok());
  const auto area = Elements(*svg, "rect", "plot-area")[0];
  const auto points = PolylinePoints(Elements(*svg, "polyline", "series-0")[0]);
  ASSERT_EQ(points.size(), 2u);
  EXPECT_NEAR(points[0].first, Attribute(area, "x"), 0.01);
  EXPECT_NEAR(points[0].second, Attribute(area, "y") + Attribute(area, "height"), 0.01);
  EXPECT_NEAR(points[1].first, Attribute(area, "x") + Attribute(area, "width"), 0.01);
  EXPECT_NEAR(points[1].second, Attribute(area, "y"), 0.01);
  // Automatic ticks at round values, without floating-point noise.
  EXPECT_NE(svg->find(">0.2</text>"), std::string::npos);
  EXPECT_NE(svg->find(">0.6</text>"), std::string::npos);
  EXPECT_EQ(svg->find("0000000"), std::string::npos);
  EXPECT_NE(svg->find(">10</text>"), std::string::npos);

  // Markers outside the given range are left out; lines are clipped instead.
  LinePlot with_markers = plot;
  with_markers.series.push_back(
      {.name = "reference", .x = {5, 20, 10}, .y = {0.5, 0.5, 1}, .markers_only = true});
  const auto marked = RenderSvg(with_markers);
  ASSERT_TRUE(marked.ok());
  EXPECT_EQ(Elements(*marked, "circle", "marker-1").size(), 2u);

  // Given ticks: those outside the range are dropped.
  plot.x_ticks = {1, 5, 50};
  const auto ticked = RenderSvg(plot);
  ASSERT_TRUE(ticked.ok());
  EXPECT_NE(ticked->find(">5</text>"), std::string::npos);
  EXPECT_EQ(ticked->find(">50</text>"), std::string::npos);
}

TEST(SvgPlotTest, NanBreaksTheLine) {
  LinePlot plot;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  plot.series.push_back({.name = "gappy", .x = {1, 2, 3, 4, 5, 6}, .y = {1, 2, nan, 4, 5, 6}});
  const auto svg = RenderSvg(plot);
  ASSERT_TRUE(svg.ok()) << svg.status().ToString();
  const auto lines = Elements(*svg, "polyline", "series-0");
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(PolylinePoints(lines[0]).size(), 2u);
  EXPECT_EQ(PolylinePoints(lines[1]).size(), 3u);
  EXPECT_EQ(svg->find("nan"), std::string::npos);
  EXPECT_EQ(CheckWellFormed(*svg), "");
}

// Decimal comma and thousands grouping, to catch any locale-dependent formatting.
struct CommaPunct : std::numpunct<char> {
  char do_decimal_point() const override { return ','; }
  char do_thousands_sep() const override { return '.'; }
  std::string do_grouping() const override { return "\3"; }
};

TEST(SvgPlotTest, OutputDoesNotDependOnTheLocale) {
  LinePlot plot = RecallPlot();
  plot.series[0].y[3] = 1234.5678;  // a value with grouping and decimals
  const std::string reference = *RenderSvg(plot);
  const std::locale saved;
  std::locale::global(std::locale(std::locale::classic(), new CommaPunct));
  const std::string with_facet = *RenderSvg(plot);
  std::locale::global(saved);
  EXPECT_EQ(with_facet, reference);
}

TEST(SvgPlotTest, OutputDoesNotDependOnAGermanLocale) {
  LinePlot plot = RecallPlot();
  plot.series[0].y[3] = 1234.5678;
  const std::string reference = *RenderSvg(plot);
  const std::locale saved;
  const std::string saved_c = std::setlocale(LC_ALL, nullptr);
  bool german = false;
  for (const char* name : {"de_DE.UTF-8", "de_DE.utf8", "de_DE"}) {
    try {
      std::locale::global(std::locale(name));
      std::setlocale(LC_ALL, name);
      german = true;
      break;
    } catch (const std::runtime_error&) {
    }
  }
  if (german) {
    const std::string with_german = *RenderSvg(plot);
    std::locale::global(saved);
    std::setlocale(LC_ALL, saved_c.c_str());
    EXPECT_EQ(with_german, reference);
  } else {
    GTEST_SKIP() << "no German locale installed (OutputDoesNotDependOnTheLocale covers a facet)";
  }
}

TEST(SvgPlotTest, ErrorsNameTheProblem) {
  auto message = [](const LinePlot& plot, int w = 640, int h = 420) {
    const auto svg = RenderSvg(plot, w, h);
    EXPECT_FALSE(svg.ok());
    EXPECT_TRUE(svg.status().IsInvalidArgument());
    return svg.status().message();
  };
  auto has = [](const std::string& text, const std::string& part) {
    return text.find(part) != std::string::npos;
  };
  EXPECT_TRUE(has(message(LinePlot{}), "LinePlot.series is empty"));

  LinePlot plot = RecallPlot();
  plot.series[1].y.pop_back();
  EXPECT_TRUE(has(message(plot), "series[1] 'baseline': 50 x values, 49 y values"));

  plot = RecallPlot();
  plot.series[0].y[7] = std::numeric_limits<double>::infinity();
  EXPECT_TRUE(has(message(plot), "series[0] 'ours <CPMC>': y[7] is inf"));

  plot = RecallPlot();
  plot.y_min = 1;
  plot.y_max = 0;
  EXPECT_TRUE(has(message(plot), "LinePlot.y_min (1) is not below y_max (0)"));

  plot = RecallPlot();
  plot.x_ticks = {1, std::numeric_limits<double>::quiet_NaN()};
  EXPECT_TRUE(has(message(plot), "LinePlot.x_ticks[1]"));

  LinePlot all_nan;
  all_nan.series.push_back({.name = "n", .x = {std::nan("")}, .y = {1}});
  EXPECT_TRUE(has(message(all_nan), "no finite point"));
  all_nan.x_min = 0;
  all_nan.x_max = 1;
  all_nan.y_min = 0;
  all_nan.y_max = 1;
  EXPECT_TRUE(RenderSvg(all_nan).ok());  // an empty frame with given ranges is fine

  plot = RecallPlot();
  plot.id = "bad id\"";
  EXPECT_TRUE(has(message(plot), "LinePlot.id"));
  EXPECT_TRUE(has(message(RecallPlot(), 20, 420), "width_px"));
  EXPECT_TRUE(has(message(RecallPlot(), 640, 100000), "height_px"));
}

}  // namespace
}  // namespace hs

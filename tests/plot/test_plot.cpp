#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <tuple>
#include <algorithm>
#include <cstdio>
#include <unistd.h>

#include <libxml/parser.h>
#include <libxml/tree.h>

#include <map>
#include <set>

#include "dieselmpc/plot/figure.hpp"
#include "dieselmpc/plot/polyline.hpp"
#include "dieselmpc/plot/text.hpp"
#include "dieselmpc/plot/ticks.hpp"

using namespace dieselmpc::plot;
namespace fs = std::filesystem;

namespace {

constexpr Rgb kSeriesBlue{0, 0, 90};  // dark (is_dark) and used by nothing else in a figure

// A per-process scratch folder, removed at exit unless DMPC_KEEP_PLOTS is set.
const fs::path& scratch_dir() {
  static const fs::path dir = [] {
    fs::path d = fs::temp_directory_path() / ("dmpc_plot_test_" + std::to_string(::getpid()));
    fs::create_directories(d);
    std::atexit([] {
      if (!std::getenv("DMPC_KEEP_PLOTS")) fs::remove_all(fs::temp_directory_path() / ("dmpc_plot_test_" + std::to_string(::getpid())));
    });
    return d;
  }();
  return dir;
}

std::vector<std::uint8_t> file_bytes(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

std::string file_text(const fs::path& file) {
  const auto b = file_bytes(file);
  return {b.begin(), b.end()};
}

fs::path write_bytes(const fs::path& file, const std::vector<std::uint8_t>& bytes) {
  std::ofstream out(file, std::ios::binary);
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  return file;
}

// An SVG document parsed by libxml2 (a second implementation reading what cairo wrote).
struct Svg {
  xmlDocPtr doc = nullptr;
  explicit Svg(const std::string& text) {
    doc = xmlReadMemory(text.data(), static_cast<int>(text.size()), "figure.svg", nullptr, XML_PARSE_NONET);
  }
  ~Svg() { xmlFreeDoc(doc); }
  xmlNodePtr root() const { return doc ? xmlDocGetRootElement(doc) : nullptr; }
  std::string attr(xmlNodePtr n, const char* name) const {
    xmlChar* v = xmlGetProp(n, reinterpret_cast<const xmlChar*>(name));
    std::string s = v ? reinterpret_cast<const char*>(v) : "";
    xmlFree(v);
    return s;
  }
  // An element's presentation properties: its attributes, overridden by its style="a:b;..." entries.
  std::map<std::string, std::string> properties(xmlNodePtr n) const {
    std::map<std::string, std::string> props;
    for (xmlAttrPtr a = n->properties; a; a = a->next) props[reinterpret_cast<const char*>(a->name)] = attr(n, reinterpret_cast<const char*>(a->name));
    std::string style = props["style"];
    for (std::size_t pos = 0; pos < style.size();) {
      std::size_t end = style.find(';', pos);
      if (end == std::string::npos) end = style.size();
      const std::string item = style.substr(pos, end - pos);
      const std::size_t colon = item.find(':');
      if (colon != std::string::npos) props[item.substr(0, colon)] = item.substr(colon + 1);
      pos = end + 1;
    }
    return props;
  }
  template <class F>
  void each_element(xmlNodePtr n, F&& f) const {
    for (; n; n = n->next) {
      if (n->type != XML_ELEMENT_NODE) continue;
      f(n);
      each_element(n->children, f);
    }
  }
};

// "rgb(86.27451%,0%,0%)", "rgb(220,0,0)" or "#dc0000" against an 8-bit colour.
bool same_colour(std::string v, Rgb c) {
  v.erase(std::remove(v.begin(), v.end(), ' '), v.end());
  double r, g, b;
  if (v.size() == 7 && v[0] == '#') {
    const unsigned long x = std::stoul(v.substr(1), nullptr, 16);
    r = (x >> 16) & 0xFF, g = (x >> 8) & 0xFF, b = x & 0xFF;
  } else if (std::sscanf(v.c_str(), "rgb(%lf%%,%lf%%,%lf%%)", &r, &g, &b) == 3) {
    r *= 2.55, g *= 2.55, b *= 2.55;
  } else if (std::sscanf(v.c_str(), "rgb(%lf,%lf,%lf)", &r, &g, &b) != 3) {
    return false;
  }
  return std::abs(r - c.r) < 0.6 && std::abs(g - c.g) < 0.6 && std::abs(b - c.b) < 0.6;
}

std::size_t svg_paths(const std::string& text, const char* property, Rgb c) {
  const Svg svg(text);
  std::size_t n = 0;
  svg.each_element(svg.root(), [&](xmlNodePtr e) {
    if (std::string(reinterpret_cast<const char*>(e->name)) != "path") return;
    const auto props = svg.properties(e);
    const auto it = props.find(property);
    n += it != props.end() && same_colour(it->second, c);
  });
  return n;
}
std::size_t svg_paths_stroked(const std::string& text, Rgb c) { return svg_paths(text, "stroke", c); }
std::size_t svg_paths_filled(const std::string& text, Rgb c) { return svg_paths(text, "fill", c); }

std::uint32_t be32(const std::vector<std::uint8_t>& b, std::size_t i) {
  return (std::uint32_t(b[i]) << 24) | (std::uint32_t(b[i + 1]) << 16) | (std::uint32_t(b[i + 2]) << 8) | b[i + 3];
}

bool is_dark(Rgb c) { return c.r < 100 && c.g < 100 && c.b < 100; }
bool is_reddish(Rgb c) { return c.r > 150 && c.g < 120 && c.b < 120; }

Figure one_line_figure() {
  Figure f;
  f.title = "test";
  Panel p;
  p.y_label = "y [-]";
  Series s;
  s.label = "line";
  s.color = Rgb{0, 0, 0};
  s.t = {0, 10};
  s.y = {5, 5};  // horizontal line at y = 5
  p.series.push_back(s);
  p.y_range = std::pair{0.0, 10.0};
  f.panels.push_back(p);
  f.x_range = std::pair{0.0, 10.0};
  return f;
}

}  // namespace

// The PNG as a file: the signature and the IHDR chunk read byte by byte here (ISO/IEC 15948 5.2 and
// 11.2.2), independently of cairo, and the whole file read back by cairo's reader (which checks every
// chunk's CRC and the zlib stream) to the same pixels that render() gives.
TEST(Png, FileIsAValidPngOfTheLayoutsSize) {
  const Figure f = one_line_figure();
  const Layout L = layout(f);
  const fs::path file = scratch_dir() / "one_line.png";
  save_png(f, file);
  const auto png = file_bytes(file);
  const std::uint8_t sig[] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  ASSERT_GT(png.size(), 8u + 25 + 12);
  EXPECT_TRUE(std::equal(std::begin(sig), std::end(sig), png.begin()));
  EXPECT_EQ(be32(png, 8), 13u);
  EXPECT_EQ(std::string(png.begin() + 12, png.begin() + 16), "IHDR");
  EXPECT_EQ(be32(png, 16), static_cast<std::uint32_t>(L.width));
  EXPECT_EQ(be32(png, 20), static_cast<std::uint32_t>(L.height));
  EXPECT_EQ(png[24], 8);  // bit depth
  EXPECT_EQ(std::string(png.end() - 8, png.end() - 4), "IEND");
  const Image back = read_png(file);
  EXPECT_EQ(back.width, L.width);
  EXPECT_EQ(back.height, L.height);
  EXPECT_EQ(back.rgb, render(f).rgb);
}

TEST(Png, ReaderRejectsCorruptionNamingTheFile) {
  const fs::path good = scratch_dir() / "good.png";
  save_png(one_line_figure(), good);
  auto bytes = file_bytes(good);
  auto expect_error = [](const fs::path& file) {
    try {
      read_png(file);
      ADD_FAILURE() << "no error for " << file;
    } catch (const PlotError& e) {
      EXPECT_NE(std::string(e.what()).find(file.string()), std::string::npos) << e.what();
    }
  };
  auto bad_sig = bytes;
  bad_sig[1] = 'X';
  expect_error(write_bytes(scratch_dir() / "bad_signature.png", bad_sig));
  auto bad_crc = bytes;
  bad_crc[20] ^= 1;  // inside IHDR data (height): its CRC no longer matches
  expect_error(write_bytes(scratch_dir() / "bad_crc.png", bad_crc));
  auto truncated = bytes;
  truncated.resize(bytes.size() / 2);
  expect_error(write_bytes(scratch_dir() / "truncated.png", truncated));
  expect_error(scratch_dir() / "missing.png");
}

TEST(Ticks, HandCases) {
  auto t = nice_ticks(0, 100, 5);
  EXPECT_DOUBLE_EQ(t.step, 20);
  EXPECT_EQ(t.values, (std::vector<double>{0, 20, 40, 60, 80, 100}));
  t = nice_ticks(0, 1, 5);
  EXPECT_DOUBLE_EQ(t.step, 0.2);
  ASSERT_EQ(t.values.size(), 6u);
  EXPECT_NEAR(t.values[3], 0.6, 1e-12);
  t = nice_ticks(-3.7, 12.2, 6);  // raw 2.65 -> 2
  EXPECT_DOUBLE_EQ(t.step, 2);
  EXPECT_EQ(t.values.front(), -2);
  EXPECT_EQ(t.values.back(), 12);
  t = nice_ticks(0, 1800, 8);  // raw 225 -> 200
  EXPECT_DOUBLE_EQ(t.step, 200);
  EXPECT_EQ(t.values.size(), 10u);
  t = nice_ticks(0.0012, 0.0047, 5);  // raw 7e-4 -> 5e-4 (7 < sqrt 50)
  EXPECT_DOUBLE_EQ(t.step, 5e-4);
  EXPECT_NEAR(t.values.front(), 0.0015, 1e-15);
  EXPECT_NEAR(t.values.back(), 0.0045, 1e-15);
  t = nice_ticks(0, 75, 1);  // raw 75 -> 100 (7.5 >= sqrt 50)
  EXPECT_DOUBLE_EQ(t.step, 100);
  t = nice_ticks(5, 5, 5);  // constant: widened to [4.5, 5.5]
  EXPECT_DOUBLE_EQ(t.step, 0.2);
  EXPECT_NEAR(t.values.front(), 4.6, 1e-12);
  EXPECT_EQ(nice_range(13, 87, 5), (std::pair<double, double>{0, 100}));
  EXPECT_THROW(nice_ticks(2, 1), PlotError);
  EXPECT_THROW(nice_ticks(0, std::numeric_limits<double>::quiet_NaN()), PlotError);
}

TEST(Ticks, Labels) {
  EXPECT_EQ(tick_label(1500, 500), "1500");
  EXPECT_EQ(tick_label(0.25, 0.05), "0.25");
  EXPECT_EQ(tick_label(0.6000000000000001, 0.2), "0.6");
  EXPECT_EQ(tick_label(-1e-17, 0.2), "0.0");
  EXPECT_EQ(tick_label(-0.4, 0.2), "-0.4");
  EXPECT_EQ(tick_label(2e-5, 1e-5), "0.00002");
}

// A real (outline, proportional) font: advance widths differ per glyph, which the old 5x7 monospace
// bitmap font could not do, and text is anti-aliased: its edge pixels take many grey levels between the
// text colour and white, not only the two of a bitmap.
TEST(Text, ProportionalOutlineFontDrawnAntiAliased) {
  EXPECT_GT(detail::text_width("W", 15), 1.5 * detail::text_width("i", 15));
  EXPECT_NEAR(detail::text_width("abc", 30), 2 * detail::text_width("abc", 15), 0.5);
  EXPECT_DOUBLE_EQ(detail::text_width("", 15), 0);
  EXPECT_GT(detail::text_width("\xCF\x87", 15), 0);  // UTF-8 (chi) is drawn, not '?'
  Figure f = one_line_figure();
  f.title = "NOx and soot";
  const Layout L = layout(f);
  const Image img = render(f);
  std::set<int> greys;
  int dark = 0;
  for (int y = 0; y < static_cast<int>(L.panels[0].top); ++y)  // the title band
    for (int x = 0; x < img.width; ++x) {
      const Rgb c = img.at(x, y);
      if (c.r < 255) greys.insert(c.r);
      dark += c.r < 100;
    }
  EXPECT_GT(dark, 50);            // the title is there
  EXPECT_GT(greys.size(), 20u);   // and anti-aliased
}

TEST(Render, KnownHorizontalLineIsDrawnWhereTheLayoutSaysAndDecodesBack) {
  const Figure f = one_line_figure();
  const Layout L = layout(f);
  const Image img = render(f);
  EXPECT_EQ(img.width, f.width_px);
  EXPECT_EQ(img.height, L.height);
  const double y5 = L.py(0, 5.0);
  const auto& pl = L.panels[0];
  // Hand check of the mapping: y = 5 is the middle of a [0, 10] axis.
  EXPECT_DOUBLE_EQ(y5, pl.top + pl.height / 2);
  const int y = static_cast<int>(std::floor(y5));
  int dark = 0, checked = 0;
  for (int x = static_cast<int>(pl.left) + 20; x < static_cast<int>(pl.left + pl.width) - 20; x += 7, ++checked)
    dark += is_dark(img.at(x, y)) || is_dark(img.at(x, y - 1));
  EXPECT_EQ(dark, checked);
  // Well away from the line, inside the plot, between grid lines: background (white or grid grey).
  const Rgb away = img.at(static_cast<int>(pl.left + pl.width / 2) + 3, static_cast<int>(pl.top + pl.height * 0.8) + 3);
  EXPECT_GT(away.r, 200);
}

TEST(Render, NanPointsLeaveAGap) {
  Figure f = one_line_figure();
  auto& s = f.panels[0].series[0];
  s.t = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
  s.y.assign(11, 5.0);
  s.y[4] = s.y[5] = s.y[6] = std::numeric_limits<double>::quiet_NaN();
  const Layout L = layout(f);
  const Image img = render(f);
  const int y = static_cast<int>(std::floor(L.py(0, 5.0)));
  auto dark_at = [&](double t) {
    const int x = static_cast<int>(std::lround(L.px(0, t)));
    return is_dark(img.at(x, y)) || is_dark(img.at(x, y - 1));
  };
  EXPECT_TRUE(dark_at(1.5));
  EXPECT_TRUE(dark_at(8.5));
  EXPECT_FALSE(dark_at(4.5));  // no point between t = 3 and t = 7
  EXPECT_FALSE(dark_at(5.5));
  // A lone NaN run at the ends and an infinite value are also gaps, not errors.
  s.y[0] = std::numeric_limits<double>::infinity();
  EXPECT_NO_THROW(render(f));
  EXPECT_NO_THROW(to_svg(f));
  s.color = kSeriesBlue;
  // [1..3] and [7..10]: one stroke each, and the legend's sample
  EXPECT_EQ(svg_paths_stroked(to_svg(f), kSeriesBlue), 2u + 1);
}

TEST(Render, ReferenceLineAndLegendColour) {
  Figure f = one_line_figure();
  f.panels[0].ref_lines.push_back({8.0, "soot limit", Rgb{220, 0, 0}, Dash::Solid});
  const Layout L = layout(f);
  const Image img = render(f);
  const int y = static_cast<int>(std::floor(L.py(0, 8.0)));
  const int x = static_cast<int>(L.panels[0].left + L.panels[0].width / 3);
  EXPECT_TRUE(is_reddish(img.at(x, y)) || is_reddish(img.at(x, y - 1)));
  // legend sample right of the plot area, second row (after the series), in the line's colour
  int red = 0;
  for (int yy = 0; yy < img.height; ++yy)
    red += is_reddish(img.at(static_cast<int>(L.panels[0].left + L.panels[0].width + 20), yy));
  EXPECT_GT(red, 0);
}

TEST(Render, DashedLineHasGapsSolidHasNone) {
  Figure f = one_line_figure();
  f.panels[0].ref_lines.push_back({8.0, "", Rgb{220, 0, 0}, Dash::Dashed});
  const Layout L = layout(f);
  const auto& pl = L.panels[0];
  auto count_red = [&](const Image& img) {
    const int y = static_cast<int>(std::floor(L.py(0, 8.0)));
    int red = 0, n = 0;
    for (int x = static_cast<int>(pl.left) + 2; x < static_cast<int>(pl.left + pl.width) - 2; ++x, ++n)
      red += is_reddish(img.at(x, y)) || is_reddish(img.at(x, y - 1));
    return std::pair{red, n};
  };
  auto [red, n] = count_red(render(f));
  // 8 px on, 6 px off: a bit more than half of the row
  EXPECT_GT(red, n * 0.45);
  EXPECT_LT(red, n * 0.75);
  f.panels[0].ref_lines[0].dash = Dash::Solid;
  std::tie(red, n) = count_red(render(f));
  EXPECT_EQ(red, n);
}

TEST(Render, LongSeriesAreReducedPerPixelColumnKeepingSpikes) {
  Figure f = one_line_figure();
  auto& s = f.panels[0].series[0];
  s.t.clear(), s.y.clear();
  for (int i = 0; i <= 20000; ++i) s.t.push_back(i * 0.0005), s.y.push_back(2.0);
  s.y[7001] = 9.0;  // one-sample spike at t = 3.5005
  const Layout L = layout(f);
  const auto runs = detail::pixel_runs(L, 0, s);
  ASSERT_EQ(runs.size(), 1u);
  EXPECT_LE(runs[0].size(), 4 * static_cast<std::size_t>(L.panels[0].width + 2));
  EXPECT_DOUBLE_EQ(runs[0].front().first, L.px(0, 0));
  EXPECT_DOUBLE_EQ(runs[0].back().first, L.px(0, 10));
  double top = 1e9;
  for (const auto& [x, y] : runs[0]) top = std::min(top, y);
  EXPECT_DOUBLE_EQ(top, L.py(0, 9.0));
  const Image img = render(f);
  const int x = static_cast<int>(std::floor(L.px(0, 3.5005)));
  const int y = static_cast<int>(std::lround(L.py(0, 8.5)));
  EXPECT_TRUE(is_dark(img.at(x, y)) || is_dark(img.at(x + 1, y)) || is_dark(img.at(x - 1, y)));
  // Time going backwards (not a time series): points are kept as given.
  Series back;
  back.t = {0, 2, 1, 3};
  back.y = {1, 2, 3, 4};
  EXPECT_EQ(detail::pixel_runs(L, 0, back)[0].size(), 4u);
}

TEST(Render, StackedPanelsShareTheTimeAxis) {
  Figure f = one_line_figure();
  f.x_range.reset();
  f.panels[0].series[0].t = {100, 1900};
  Panel p2 = f.panels[0];
  p2.series[0].t = {0, 1800};
  f.panels.push_back(p2);
  const Layout L = layout(f);
  ASSERT_EQ(L.panels.size(), 2u);
  EXPECT_DOUBLE_EQ(L.panels[0].x_lo, 0);
  EXPECT_DOUBLE_EQ(L.panels[0].x_hi, 1900);
  EXPECT_DOUBLE_EQ(L.panels[1].x_lo, 0);
  EXPECT_DOUBLE_EQ(L.panels[1].x_hi, 1900);
  EXPECT_FALSE(L.panels[0].x_labels);
  EXPECT_TRUE(L.panels[1].x_labels);
  EXPECT_DOUBLE_EQ(L.panels[0].left, L.panels[1].left);
  EXPECT_DOUBLE_EQ(L.panels[0].width, L.panels[1].width);
  EXPECT_GT(L.panels[1].top, L.panels[0].top + L.panels[0].height);
  EXPECT_EQ(L.height, render(f).height);
}

TEST(Render, SideBySideScatterWithEqualAxesAndIdentityLine) {
  Figure f;
  f.title = "predicted vs measured";
  f.arrangement = Arrangement::SideBySide;
  f.panel_height_px = 300;
  for (int k = 0; k < 2; ++k) {
    Panel p;
    p.title = k == 0 ? "NOx" : "soot";
    p.x_label = "measured";
    p.y_label = "predicted";
    p.equal_axes = true;
    p.identity_line = true;
    Series s;
    s.label = "test";
    s.line = false;
    s.marker = k == 0 ? Marker::Dot : Marker::Cross;
    s.color = Rgb{220, 0, 0};
    s.marker_px = 7;
    s.t = {10, 20, 90};  // measured
    s.y = {15, 60, 80};  // predicted
    p.series.push_back(s);
    f.panels.push_back(p);
  }
  const Layout L = layout(f);
  ASSERT_EQ(L.panels.size(), 2u);
  EXPECT_DOUBLE_EQ(L.panels[0].top, L.panels[1].top);
  EXPECT_GT(L.panels[1].left, L.panels[0].left + L.panels[0].width);
  EXPECT_DOUBLE_EQ(L.panels[0].width, 300);
  EXPECT_TRUE(L.panels[0].x_labels && L.panels[1].x_labels);
  // equal axes: one range for x and y, covering 10..90 with headroom, on nice ticks
  EXPECT_DOUBLE_EQ(L.panels[0].x_lo, L.panels[0].y_lo);
  EXPECT_DOUBLE_EQ(L.panels[0].x_hi, L.panels[0].y_hi);
  EXPECT_DOUBLE_EQ(L.panels[0].x_lo, 0);
  EXPECT_DOUBLE_EQ(L.panels[0].x_hi, 100);
  EXPECT_GE(L.width, static_cast<int>(L.panels[1].left + L.panels[1].width));
  const Image img = render(f);
  EXPECT_EQ(img.width, L.width);
  auto at = [&](std::size_t p, double x, double y) {
    return img.at(static_cast<int>(std::floor(L.px(p, x))), static_cast<int>(std::floor(L.py(p, y))));
  };
  EXPECT_TRUE(is_reddish(at(0, 20, 60)));   // dot centre
  EXPECT_TRUE(is_reddish(at(1, 20, 60)));   // cross centre
  EXPECT_FALSE(is_reddish(at(0, 20, 40)));  // no line between markers
  const Rgb diag = at(0, 50, 50);           // identity line, grey
  EXPECT_LT(diag.r, 200);
  EXPECT_NEAR(diag.r, diag.b, 10);
  // In the SVG: no line through the markers (no stroke with the markers' colour except the two
  // crosses of panel 2... and the legend's), the dots filled, the crosses stroked.
  const std::string svg = to_svg(f);
  EXPECT_EQ(svg_paths_filled(svg, Rgb{220, 0, 0}), 3u + 1);    // panel 1: 3 dots + the legend's
  EXPECT_EQ(svg_paths_stroked(svg, Rgb{220, 0, 0}), 3u + 1);  // panel 2: 3 crosses + the legend's
  f.panels[0].series[0].marker = Marker::None;
  EXPECT_THROW(layout(f), PlotError);  // neither line nor marker
}

TEST(Render, ClearErrors) {
  Figure f = one_line_figure();
  f.panels[0].series[0].t.clear();
  f.panels[0].series[0].y.clear();
  try {
    render(f);
    FAIL();
  } catch (const PlotError& e) {
    EXPECT_NE(std::string(e.what()).find("figure 'test' panel 1 series 'line': empty series"), std::string::npos)
        << e.what();
  }
  f = one_line_figure();
  f.panels[0].series[0].y = {1, std::numeric_limits<double>::quiet_NaN()};
  f.panels[0].series[0].t = {std::numeric_limits<double>::quiet_NaN(), 1};
  EXPECT_THROW(render(f), PlotError);  // no finite point
  f = one_line_figure();
  f.panels[0].series[0].y = {1};
  EXPECT_THROW(render(f), PlotError);  // length mismatch
  f = one_line_figure();
  f.panels[0].series.clear();
  EXPECT_THROW(to_svg(f), PlotError);
  f.panels.clear();
  EXPECT_THROW(render(f), PlotError);
}

// The three file formats of one figure, each read back: PNG by cairo's reader, SVG by libxml2, PDF by
// its header, page box and font resources (ISO 32000-1 7.5.2, 7.7.3.3, 9.6.2).
TEST(Files, PngSvgAndPdfAreWrittenAndReadBack) {
  const fs::path dir = scratch_dir() / "files";
  fs::create_directories(dir);
  Figure f;
  f.title = "NOx and soot, baseline vs EMPC-B";
  for (int k = 0; k < 2; ++k) {
    Panel p;
    p.title = k == 0 ? "(a) NOx" : "(b) soot";
    p.y_label = k == 0 ? "NOx [ppm]" : "soot [%]";
    for (int s = 0; s < 2; ++s) {
      Series ser;
      ser.label = s == 0 ? "w/o EMPC" : "EMPC-B";
      for (int i = 0; i <= 600; ++i) {
        const double t = i * 0.5;
        ser.t.push_back(t);
        ser.y.push_back((k == 0 ? 400 : 3) * (1 + 0.4 * std::sin(t / 20 + s) + 0.1 * s));
      }
      p.series.push_back(ser);
    }
    if (k == 1) p.ref_lines.push_back({4.0, "soot limit"});
    f.panels.push_back(p);
  }
  const Layout L = layout(f);
  save_png(f, dir / "demo.png");
  save_svg(f, dir / "demo.svg");
  save_pdf(f, dir / "demo.pdf");

  const Image img = read_png(dir / "demo.png");
  EXPECT_EQ(img.width, f.width_px);
  EXPECT_EQ(img.height, L.height);
  // The legend's third row of panel 2 (after the two series) is the soot limit: its red sample and its
  // label's dark glyphs right of it.
  const auto& pl = L.panels[1];
  const double lx = pl.left + pl.width + 8, yc = pl.top + 4 + 2 * 22 + 11;
  EXPECT_TRUE(is_reddish(img.at(static_cast<int>(lx + 15), static_cast<int>(yc))));
  int label_dark = 0;
  for (int y = static_cast<int>(yc) - 10; y <= static_cast<int>(yc) + 5; ++y)
    for (int x = static_cast<int>(lx + 38); x < static_cast<int>(lx + 38 + detail::text_width("soot limit", 15)); ++x)
      label_dark += img.at(x, y).r < 128;
  EXPECT_GT(label_dark, 30);

  const std::string svg_text = file_text(dir / "demo.svg");
  const Svg svg(svg_text);
  ASSERT_NE(svg.root(), nullptr) << "the SVG is not well-formed XML";
  EXPECT_STREQ(reinterpret_cast<const char*>(svg.root()->name), "svg");
  EXPECT_EQ(std::stod(svg.attr(svg.root(), "width")), L.width);
  EXPECT_EQ(std::stod(svg.attr(svg.root(), "height")), L.height);
  const Svg in_memory(to_svg(f));  // to_svg draws the same document as save_svg
  ASSERT_NE(in_memory.root(), nullptr);
  EXPECT_EQ(in_memory.attr(in_memory.root(), "viewBox"), svg.attr(svg.root(), "viewBox"));
  std::size_t glyph_uses = 0;
  svg.each_element(svg.root(), [&](xmlNodePtr e) { glyph_uses += std::string(reinterpret_cast<const char*>(e->name)) == "use"; });
  EXPECT_GT(glyph_uses, std::string("soot limit").size());  // text drawn as the font's glyph outlines
  EXPECT_EQ(svg_paths_stroked(svg_text, Rgb{200, 0, 0}), 2u);  // the soot limit and its legend sample

  const std::string pdf = file_text(dir / "demo.pdf");
  EXPECT_EQ(pdf.rfind("%PDF-1.", 0), 0u);
  EXPECT_NE(pdf.find("%%EOF", pdf.size() - 8), std::string::npos);
  EXPECT_NE(pdf.find("/MediaBox [ 0 0 " + std::to_string(L.width) + " " + std::to_string(L.height) + " ]"),
            std::string::npos);
  // The font resolved through fontconfig is embedded and named (a subset: "ABCDEF+DejaVuSans").
  EXPECT_NE(pdf.find("+DejaVuSans"), std::string::npos) << "fonts-dejavu-core (scripts/setup.sh) is not used";
  EXPECT_NE(pdf.find("/FontFile"), std::string::npos);

  EXPECT_THROW(save_png(f, dir / "missing_dir" / "x.png"), PlotError);
  EXPECT_THROW(save_svg(f, dir / "missing_dir" / "x.svg"), PlotError);
  EXPECT_THROW(save_pdf(f, dir / "missing_dir" / "x.pdf"), PlotError);
}

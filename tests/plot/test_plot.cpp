#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <tuple>
#include <unistd.h>

#include "plot/figure.hpp"
#include "plot/font.hpp"
#include "plot/png.hpp"
#include "plot/polyline.hpp"
#include "plot/ticks.hpp"

using namespace dieselmpc::plot;
namespace fs = std::filesystem;

namespace {

std::vector<std::uint8_t> bytes_of(std::string_view s) { return {s.begin(), s.end()}; }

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

// Published check values of the two checksums (the "123456789" CRC-32 check of the CRC catalogue;
// RFC 1950's example-style Adler-32 of "Wikipedia").
TEST(Checksums, KnownValues) {
  EXPECT_EQ(crc32(bytes_of("123456789")), 0xCBF43926u);
  EXPECT_EQ(crc32(bytes_of("")), 0u);
  EXPECT_EQ(adler32(bytes_of("Wikipedia")), 0x11E60398u);
  EXPECT_EQ(adler32(bytes_of("")), 1u);
  // Running values continue across pieces.
  EXPECT_EQ(crc32(bytes_of("6789"), crc32(bytes_of("12345"))), 0xCBF43926u);
  EXPECT_EQ(adler32(bytes_of("pedia"), adler32(bytes_of("Wiki"))), 0x11E60398u);
  // Long input: a = 1 + 255 n, b = n + 255 n (n + 1) / 2, both mod 65521 (exercises the deferred modulo).
  const std::vector<std::uint8_t> ff(100000, 0xFF);
  const std::uint64_t n = ff.size(), a = (1 + 255 * n) % 65521, b = (n + 255 * n * (n + 1) / 2) % 65521;
  EXPECT_EQ(adler32(ff), static_cast<std::uint32_t>((b << 16) | a));
}

TEST(Png, StructureOfTheEncodedFile) {
  Image img(7, 3, {10, 20, 30});
  img.set(6, 2, {255, 0, 128});
  const auto png = encode_png(img);
  const std::uint8_t sig[] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  ASSERT_GT(png.size(), 8u + 25 + 12 + 12);
  EXPECT_TRUE(std::equal(std::begin(sig), std::end(sig), png.begin()));
  // IHDR first: length 13, width, height, bit depth 8, colour type 2 (RGB)
  EXPECT_EQ(be32(png, 8), 13u);
  EXPECT_EQ(std::string(png.begin() + 12, png.begin() + 16), "IHDR");
  EXPECT_EQ(be32(png, 16), 7u);
  EXPECT_EQ(be32(png, 20), 3u);
  EXPECT_EQ(png[24], 8);
  EXPECT_EQ(png[25], 2);
  // Walk every chunk and check its CRC over type + data.
  std::size_t pos = 8;
  std::vector<std::string> types;
  while (pos < png.size()) {
    const std::uint32_t len = be32(png, pos);
    types.emplace_back(png.begin() + pos + 4, png.begin() + pos + 8);
    EXPECT_EQ(crc32(std::span(png).subspan(pos + 4, len + 4)), be32(png, pos + 8 + len)) << types.back();
    pos += 12 + len;
  }
  EXPECT_EQ(pos, png.size());
  EXPECT_EQ(types, (std::vector<std::string>{"IHDR", "IDAT", "IEND"}));
  const Image back = decode_png(png);
  EXPECT_EQ(back.width, 7);
  EXPECT_EQ(back.height, 3);
  EXPECT_EQ(back.rgb, img.rgb);
}

TEST(Png, ReaderRejectsCorruption) {
  Image img(4, 4, {1, 2, 3});
  auto png = encode_png(img);
  auto bad_sig = png;
  bad_sig[1] = 'X';
  EXPECT_THROW(decode_png(bad_sig), PlotError);
  auto bad_crc = png;
  bad_crc[20] ^= 1;  // inside IHDR data (height)
  try {
    decode_png(bad_crc, "x.png");
    FAIL();
  } catch (const PlotError& e) {
    EXPECT_NE(std::string(e.what()).find("CRC mismatch in chunk IHDR"), std::string::npos) << e.what();
  }
  auto truncated = png;
  truncated.resize(png.size() - 12);  // no IEND
  EXPECT_THROW(decode_png(truncated), PlotError);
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

TEST(Font, EveryPrintableAsciiHasAGlyphAndDigitsDiffer) {
  for (char c = '!'; c <= '~'; ++c) {
    const auto& g = font::glyph(c);
    int bits = 0;
    for (auto r : g) bits += __builtin_popcount(r);
    EXPECT_GT(bits, 0) << "glyph '" << c << "' is blank";
  }
  for (char a = '0'; a <= '9'; ++a)
    for (char b = a + 1; b <= '9'; ++b) EXPECT_NE(font::glyph(a), font::glyph(b)) << a << b;
  EXPECT_EQ(font::glyph('\x01'), font::glyph('?'));
  EXPECT_EQ(font::text_width("ab", 2), (2 * font::kAdvance - 1) * 2);
  EXPECT_EQ(font::text_width("\xCF\x87", 1), font::kGlyphW);  // one UTF-8 character (chi) counts once
}

TEST(Render, KnownHorizontalLineIsDrawnWhereTheLayoutSaysAndDecodesBack) {
  const Figure f = one_line_figure();
  const Layout L = layout(f);
  const auto png = encode_png(render(f));
  const Image img = decode_png(png);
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
  const std::string svg = to_svg(f);
  std::size_t lines = 0;
  for (std::size_t p = svg.find("<polyline"); p != std::string::npos; p = svg.find("<polyline", p + 1)) ++lines;
  EXPECT_EQ(lines, 2u);  // [1..3] and [7..10]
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
  const std::string svg = to_svg(f);
  EXPECT_EQ(svg.find("<polyline"), std::string::npos);
  EXPECT_NE(svg.find("<circle"), std::string::npos);
  EXPECT_NE(svg.find("<path d=\"M"), std::string::npos);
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

TEST(Files, PngAndSvgAreWritten) {
  const fs::path dir = fs::temp_directory_path() / ("dmpc_plot_test_" + std::to_string(::getpid()));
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
  save_png(f, dir / "demo.png");
  save_svg(f, dir / "demo.svg");
  const Image img = read_png(dir / "demo.png");
  EXPECT_EQ(img.width, f.width_px);
  std::ifstream svg(dir / "demo.svg");
  const std::string text((std::istreambuf_iterator<char>(svg)), std::istreambuf_iterator<char>());
  EXPECT_EQ(text.rfind("<svg", 0), 0u);
  EXPECT_NE(text.find("soot limit"), std::string::npos);
  EXPECT_NE(text.find("</svg>"), std::string::npos);
  if (!std::getenv("DMPC_KEEP_PLOTS")) fs::remove_all(dir);
  EXPECT_THROW(save_png(f, dir / "missing_dir" / "x.png"), PlotError);
}

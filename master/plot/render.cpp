// The rasteriser: lines as coverage of a capsule around each segment (distance from the pixel
// centre, 1 px soft edge = antialiasing), accumulated as the maximum per pixel over a whole polyline
// before compositing, so joints are not drawn twice darker; text from the bitmap font.
#include <algorithm>
#include <cmath>

#include "plot/figure.hpp"
#include "plot/font.hpp"
#include "plot/layout_constants.hpp"
#include "plot/polyline.hpp"
#include "plot/ticks.hpp"

namespace dieselmpc::plot {
namespace {

using namespace layout_constants;

struct Rect {
  int x0, y0, x1, y1;  // half-open
};

Rgb mix(Rgb bg, Rgb fg, float a) {
  auto m = [a](std::uint8_t b, std::uint8_t f) {
    return static_cast<std::uint8_t>(std::lround(b + (static_cast<float>(f) - b) * a));
  };
  return {m(bg.r, fg.r), m(bg.g, fg.g), m(bg.b, fg.b)};
}

class Painter {
public:
  explicit Painter(Image& img) : img_(img), cover_(static_cast<std::size_t>(img.width) * img.height, 0.f) {}

  void fill_rect(int x0, int y0, int x1, int y1, Rgb c) {
    for (int y = std::max(0, y0); y < std::min(img_.height, y1); ++y)
      for (int x = std::max(0, x0); x < std::min(img_.width, x1); ++x) img_.set(x, y, c);
  }
  void hline(int x0, int x1, int y, Rgb c) { fill_rect(x0, y, x1 + 1, y + 1, c); }
  void vline(int x, int y0, int y1, Rgb c) { fill_rect(x, y0, x + 1, y1 + 1, c); }

  // One polyline (a list of finite runs) in colour c, clipped to `clip`.
  void polyline(const std::vector<std::vector<std::pair<double, double>>>& runs, Rgb c, double width, Dash dash,
                Rect clip) {
    bx0_ = img_.width, by0_ = img_.height, bx1_ = 0, by1_ = 0;
    const double period = dash == Dash::Dashed ? 14 : 6, on = dash == Dash::Dashed ? 8 : 2.5;
    for (const auto& run : runs) {
      double s0 = 0;
      if (run.size() == 1) segment(run[0], run[0], width, dash, period, on, 0, clip);
      for (std::size_t i = 1; i < run.size(); ++i) {
        segment(run[i - 1], run[i], width, dash, period, on, s0, clip);
        s0 += std::hypot(run[i].first - run[i - 1].first, run[i].second - run[i - 1].second);
      }
    }
    for (int y = by0_; y < by1_; ++y)
      for (int x = bx0_; x < bx1_; ++x) {
        float& a = cover_[static_cast<std::size_t>(y) * img_.width + x];
        if (a > 0) img_.set(x, y, mix(img_.at(x, y), c, std::min(a, 1.f))), a = 0;
      }
  }

  void text(double x, double y_top, std::string_view s, int scale, Rgb c, bool vertical = false) {
    // vertical: reads bottom to top, (x, y_top) is then the bottom-left corner of the text.
    int pen = 0;
    for (std::size_t i = 0; i < s.size(); ++i) {
      const auto u = static_cast<unsigned char>(s[i]);
      if ((u & 0xC0) == 0x80) continue;
      const font::Glyph& g = font::glyph(u < 0x80 ? s[i] : '?');
      for (int r = 0; r < font::kGlyphRows; ++r)
        for (int col = 0; col < font::kGlyphW; ++col) {
          if (!(g[r] >> (font::kGlyphW - 1 - col) & 1)) continue;
          const int gx = pen + col * scale, gy = r * scale;
          const int X = static_cast<int>(std::lround(x)), Y = static_cast<int>(std::lround(y_top));
          if (!vertical) fill_rect(X + gx, Y + gy, X + gx + scale, Y + gy + scale, c);
          else fill_rect(X + gy, Y - gx - scale, X + gy + scale, Y - gx, c);
        }
      pen += font::kAdvance * scale;
    }
  }

private:
  void segment(std::pair<double, double> a, std::pair<double, double> b, double width, Dash dash, double period,
               double on, double s0, Rect clip) {
    const double hw = width / 2, ext = hw + 1;
    const int x0 = std::max(clip.x0, static_cast<int>(std::floor(std::min(a.first, b.first) - ext)));
    const int x1 = std::min(clip.x1, static_cast<int>(std::ceil(std::max(a.first, b.first) + ext)));
    const int y0 = std::max(clip.y0, static_cast<int>(std::floor(std::min(a.second, b.second) - ext)));
    const int y1 = std::min(clip.y1, static_cast<int>(std::ceil(std::max(a.second, b.second) + ext)));
    if (x0 >= x1 || y0 >= y1) return;
    bx0_ = std::min(bx0_, x0), by0_ = std::min(by0_, y0), bx1_ = std::max(bx1_, x1), by1_ = std::max(by1_, y1);
    const double dx = b.first - a.first, dy = b.second - a.second, len2 = dx * dx + dy * dy, len = std::sqrt(len2);
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) {
        const double cx = x + 0.5 - a.first, cy = y + 0.5 - a.second;
        const double u = len2 > 0 ? std::clamp((cx * dx + cy * dy) / len2, 0.0, 1.0) : 0.0;
        if (dash != Dash::Solid && std::fmod(s0 + u * len, period) >= on) continue;
        const double d = std::hypot(cx - u * dx, cy - u * dy);
        const float cov = static_cast<float>(std::clamp(hw + 0.5 - d, 0.0, 1.0));
        float& acc = cover_[static_cast<std::size_t>(y) * img_.width + x];
        acc = std::max(acc, cov);
      }
  }

  Image& img_;
  std::vector<float> cover_;
  int bx0_ = 0, by0_ = 0, bx1_ = 0, by1_ = 0;
};

constexpr Rgb kBlack{0, 0, 0}, kGrid{225, 225, 225}, kText{20, 20, 20}, kIdentity{150, 150, 150};

// Marker shapes as pixel polylines centred on each finite point (a dot is a zero-length capsule).
void add_marker(std::vector<detail::Run>& runs, double x, double y, Marker m, double size) {
  const double h = size / 2;
  if (m == Marker::Dot) {
    runs.push_back({{x, y}});
  } else {
    runs.push_back({{x - h, y - h}, {x + h, y + h}});
    runs.push_back({{x - h, y + h}, {x + h, y - h}});
  }
}

std::vector<detail::Run> marker_runs(const Layout& L, std::size_t p, const Series& s) {
  std::vector<detail::Run> runs;
  for (std::size_t i = 0; i < s.t.size(); ++i)
    if (std::isfinite(s.t[i]) && std::isfinite(s.y[i]))
      add_marker(runs, L.px(p, s.t[i]), L.py(p, s.y[i]), s.marker, s.marker_px);
  return runs;
}

// A dot's disc has the marker's diameter; a cross is drawn with thin strokes.
double marker_stroke(const Series& s) { return s.marker == Marker::Dot ? s.marker_px : 1.5; }

}  // namespace

Image render(const Figure& f) {
  const Layout L = layout(f);
  Image img(L.width, L.height);
  Painter pt(img);
  const int th = 7 * kTextScale;  // cap height of label text
  if (!f.title.empty())
    pt.text(L.width / 2.0 - font::text_width(f.title, kTitleScale) / 2.0, kMarginTop, f.title, kTitleScale, kText);

  for (std::size_t p = 0; p < L.panels.size(); ++p) {
    const PanelLayout& pl = L.panels[p];
    const Panel& P = f.panels[p];
    const int left = static_cast<int>(pl.left), top = static_cast<int>(pl.top);
    const int right = static_cast<int>(pl.left + pl.width), bottom = static_cast<int>(pl.top + pl.height);
    for (double t : pl.x_ticks) {
      const int x = static_cast<int>(std::lround(L.px(p, t)));
      pt.vline(x, top, bottom, kGrid);
      pt.vline(x, bottom, bottom + 5, kBlack);
      if (pl.x_labels) {
        const std::string s = tick_label(t, pl.x_step);
        pt.text(x - font::text_width(s, kTextScale) / 2.0, bottom + 9, s, kTextScale, kText);
      }
    }
    for (double v : pl.y_ticks) {
      const int y = static_cast<int>(std::lround(L.py(p, v)));
      pt.hline(left, right, y, kGrid);
      pt.hline(left - 5, left, y, kBlack);
      const std::string s = tick_label(v, pl.y_step);
      pt.text(left - 9 - font::text_width(s, kTextScale), y - th / 2.0, s, kTextScale, kText);
    }
    // y label, vertical, centred on the panel
    if (!P.y_label.empty())
      pt.text(pl.left - kMarginLeft + 8, pl.top + pl.height / 2 + font::text_width(P.y_label, kTextScale) / 2.0,
              P.y_label, kTextScale, kText, true);
    const std::string& x_label = P.x_label.empty() ? f.x_label : P.x_label;
    if (pl.x_labels && !x_label.empty())
      pt.text(pl.left + pl.width / 2 - font::text_width(x_label, kTextScale) / 2.0, pl.top + pl.height + 36, x_label,
              kTextScale, kText);

    const Rect clip{left + 1, top + 1, right, bottom};
    if (P.identity_line) {
      const double lo = std::max(pl.x_lo, pl.y_lo), hi = std::min(pl.x_hi, pl.y_hi);
      if (hi > lo) pt.polyline({{{L.px(p, lo), L.py(p, lo)}, {L.px(p, hi), L.py(p, hi)}}}, kIdentity, 1.5, Dash::Solid, clip);
    }
    for (const RefLine& r : P.ref_lines) {
      const double y = L.py(p, r.y);
      pt.polyline({{{pl.left, y}, {pl.left + pl.width, y}}}, r.color, 2.0, r.dash, clip);
    }
    for (std::size_t k = 0; k < P.series.size(); ++k) {
      const Series& s = P.series[k];
      const Rgb c = s.color.value_or(palette(k));
      if (s.line) pt.polyline(detail::pixel_runs(L, p, s), c, s.width_px, s.dash, clip);
      if (s.marker != Marker::None)
        pt.polyline(marker_runs(L, p, s), c, marker_stroke(s), Dash::Solid, clip);
    }
    // frame on top of the data
    pt.hline(left, right, top, kBlack);
    pt.hline(left, right, bottom, kBlack);
    pt.vline(left, top, bottom, kBlack);
    pt.vline(right, top, bottom, kBlack);
    if (!P.title.empty()) pt.text(left + 8, top + 8, P.title, kTextScale, kText);

    // legend, right of the plot area
    double ly = pl.top + 4;
    const double lx = pl.left + pl.width + kLegendPad;
    const Rect all{0, 0, img.width, img.height};
    auto entry = [&](const std::string& label, Rgb c, Dash d, double w, const Series* s) {
      if (label.empty()) return;
      const double yc = ly + kLegendRowH / 2;
      if (!s || s->line) pt.polyline({{{lx, yc}, {lx + kLegendSample, yc}}}, c, w, d, all);
      if (s && s->marker != Marker::None) {
        std::vector<detail::Run> runs;
        add_marker(runs, lx + kLegendSample / 2, yc, s->marker, s->marker_px);
        pt.polyline(runs, c, marker_stroke(*s), Dash::Solid, all);
      }
      pt.text(lx + kLegendSample + kLegendPad, yc - th / 2.0, label, kTextScale, kText);
      ly += kLegendRowH;
    };
    for (std::size_t k = 0; k < P.series.size(); ++k)
      entry(P.series[k].label, P.series[k].color.value_or(palette(k)), P.series[k].dash, P.series[k].width_px,
            &P.series[k]);
    for (const RefLine& r : P.ref_lines) entry(r.label, r.color, r.dash, 2.0, nullptr);
  }
  return img;
}

}  // namespace dieselmpc::plot

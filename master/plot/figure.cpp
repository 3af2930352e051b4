#include "plot/figure.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>

#include "plot/font.hpp"
#include "plot/layout_constants.hpp"
#include "plot/ticks.hpp"

namespace dieselmpc::plot {

Rgb palette(std::size_t index) {
  // Hues far apart and dark enough to read on white; black first for the baseline/actual signal.
  static constexpr Rgb kColors[] = {{0, 0, 0},       {31, 119, 180}, {214, 39, 40},  {44, 160, 44},
                                    {255, 127, 14},  {148, 103, 189}, {140, 86, 75}, {227, 119, 194},
                                    {127, 127, 127}, {23, 190, 207}};
  return kColors[index % std::size(kColors)];
}

namespace {

std::string where(const Figure& f, std::size_t p, const Series* s) {
  std::string w = "figure '" + f.title + "' panel " + std::to_string(p + 1);
  if (s) w += " series '" + s->label + "'";
  return w;
}

}  // namespace

Layout layout(const Figure& f) {
  using namespace layout_constants;
  if (f.panels.empty()) throw PlotError("figure '" + f.title + "': no panels");
  if (f.width_px < 200 || f.panel_height_px < 60) throw PlotError("figure '" + f.title + "': size too small");
  const double inf = std::numeric_limits<double>::infinity();
  double t_lo = inf, t_hi = -inf;
  std::vector<std::pair<double, double>> y_data(f.panels.size(), {inf, -inf});
  int legend_w = 0;
  for (std::size_t p = 0; p < f.panels.size(); ++p) {
    const Panel& P = f.panels[p];
    if (P.series.empty()) throw PlotError(where(f, p, nullptr) + ": no series");
    for (const Series& s : P.series) {
      if (s.t.size() != s.y.size())
        throw PlotError(where(f, p, &s) + ": " + std::to_string(s.t.size()) + " times but " +
                        std::to_string(s.y.size()) + " values");
      std::size_t finite = 0;
      for (std::size_t i = 0; i < s.t.size(); ++i) {
        if (!std::isfinite(s.t[i]) || !std::isfinite(s.y[i])) continue;
        ++finite;
        t_lo = std::min(t_lo, s.t[i]), t_hi = std::max(t_hi, s.t[i]);
        y_data[p].first = std::min(y_data[p].first, s.y[i]);
        y_data[p].second = std::max(y_data[p].second, s.y[i]);
      }
      if (finite == 0)
        throw PlotError(where(f, p, &s) + (s.t.empty() ? ": empty series (no points)" : ": no finite point"));
      if (!s.label.empty()) legend_w = std::max(legend_w, font::text_width(s.label, kTextScale));
    }
    for (const RefLine& r : P.ref_lines) {
      if (!std::isfinite(r.y)) throw PlotError(where(f, p, nullptr) + ": reference line '" + r.label + "' is not finite");
      y_data[p].first = std::min(y_data[p].first, r.y);
      y_data[p].second = std::max(y_data[p].second, r.y);
      if (!r.label.empty()) legend_w = std::max(legend_w, font::text_width(r.label, kTextScale));
    }
  }
  Layout L;
  if (f.x_range) {
    t_lo = f.x_range->first, t_hi = f.x_range->second;
    if (!(t_hi > t_lo)) throw PlotError("figure '" + f.title + "': x range is empty or reversed");
  } else if (t_hi == t_lo) {
    t_lo -= 0.5, t_hi += 0.5;
  }
  L.x_lo = t_lo, L.x_hi = t_hi;
  const Ticks xt = nice_ticks(t_lo, t_hi, kXTicks);
  L.x_ticks = xt.values, L.x_step = xt.step;

  const double top0 = f.title.empty() ? kMarginTop : kMarginTop + kTitleH;
  const double right = kMarginRight + (legend_w > 0 ? legend_w + kLegendSample + 3 * kLegendPad : 0);
  const double plot_w = f.width_px - kMarginLeft - right;
  if (plot_w < 50) throw PlotError("figure '" + f.title + "': legend labels leave no room for the plot");
  for (std::size_t p = 0; p < f.panels.size(); ++p) {
    PanelLayout pl{};
    pl.left = kMarginLeft;
    pl.top = top0 + p * (f.panel_height_px + kPanelGap);
    pl.width = plot_w;
    pl.height = f.panel_height_px;
    if (const auto& r = f.panels[p].y_range) {
      if (!(r->second > r->first)) throw PlotError(where(f, p, nullptr) + ": y range is empty or reversed");
      pl.y_lo = r->first, pl.y_hi = r->second;
    } else {
      // 5 % headroom so that a peak does not sit on the frame (and under the panel title)
      const double pad = 0.05 * (y_data[p].second - y_data[p].first);
      std::tie(pl.y_lo, pl.y_hi) = nice_range(y_data[p].first - pad, y_data[p].second + pad, kYTicks);
    }
    const Ticks yt = nice_ticks(pl.y_lo, pl.y_hi, kYTicks);
    pl.y_ticks = yt.values, pl.y_step = yt.step;
    L.panels.push_back(pl);
  }
  L.width = f.width_px;
  L.height = static_cast<int>(L.panels.back().top + L.panels.back().height + kMarginBottom);
  return L;
}

void save_png(const Figure& figure, const std::filesystem::path& file) { write_png(file, render(figure)); }

void save_svg(const Figure& figure, const std::filesystem::path& file) {
  const std::string svg = to_svg(figure);
  std::ofstream o(file);
  if (!o) throw PlotError("save_svg: cannot open " + file.string() + " for writing");
  o << svg;
  if (!o) throw PlotError("save_svg: writing " + file.string() + " failed");
}

}  // namespace dieselmpc::plot

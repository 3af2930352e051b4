#include "dieselmpc/plot/figure.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "layout_constants.hpp"
#include "dieselmpc/plot/text.hpp"
#include "dieselmpc/plot/ticks.hpp"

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
  const bool side = f.arrangement == Arrangement::SideBySide;
  const double inf = std::numeric_limits<double>::infinity();
  using Range = std::pair<double, double>;
  std::vector<Range> x_data(f.panels.size(), {inf, -inf}), y_data(f.panels.size(), {inf, -inf});
  std::vector<double> legend_w(f.panels.size(), 0);
  for (std::size_t p = 0; p < f.panels.size(); ++p) {
    const Panel& P = f.panels[p];
    if (P.series.empty()) throw PlotError(where(f, p, nullptr) + ": no series");
    for (const Series& s : P.series) {
      if (s.t.size() != s.y.size())
        throw PlotError(where(f, p, &s) + ": " + std::to_string(s.t.size()) + " times but " +
                        std::to_string(s.y.size()) + " values");
      if (!s.line && s.marker == Marker::None) throw PlotError(where(f, p, &s) + ": neither line nor marker");
      std::size_t finite = 0;
      for (std::size_t i = 0; i < s.t.size(); ++i) {
        if (!std::isfinite(s.t[i]) || !std::isfinite(s.y[i])) continue;
        ++finite;
        x_data[p].first = std::min(x_data[p].first, s.t[i]), x_data[p].second = std::max(x_data[p].second, s.t[i]);
        y_data[p].first = std::min(y_data[p].first, s.y[i]), y_data[p].second = std::max(y_data[p].second, s.y[i]);
      }
      if (finite == 0)
        throw PlotError(where(f, p, &s) + (s.t.empty() ? ": empty series (no points)" : ": no finite point"));
      if (!s.label.empty()) legend_w[p] = std::max(legend_w[p], detail::text_width(s.label, kTextPx));
    }
    for (const RefLine& r : P.ref_lines) {
      if (!std::isfinite(r.y)) throw PlotError(where(f, p, nullptr) + ": reference line '" + r.label + "' is not finite");
      y_data[p].first = std::min(y_data[p].first, r.y);
      y_data[p].second = std::max(y_data[p].second, r.y);
      if (!r.label.empty()) legend_w[p] = std::max(legend_w[p], detail::text_width(r.label, kTextPx));
    }
  }
  auto check_range = [&](const Range& r, const std::string& what) {
    if (!(r.second > r.first)) throw PlotError(what + ": range is empty or reversed");
    return r;
  };
  auto padded = [&](Range r) {  // 5 % headroom so that a peak does not sit on the frame (and under the title)
    const double pad = 0.05 * (r.second - r.first);
    return nice_range(r.first - pad, r.second + pad, kYTicks);
  };
  auto legend_space = [&](double w) { return w > 0 ? w + kLegendSample + 3 * kLegendPad : 0.0; };

  // The x range of a stacked figure: all panels' data, exact (a time axis starts where the run starts).
  Range shared_x{inf, -inf};
  for (const Range& r : x_data) shared_x = {std::min(shared_x.first, r.first), std::max(shared_x.second, r.second)};
  if (f.x_range) shared_x = check_range(*f.x_range, "figure '" + f.title + "': x");
  else if (shared_x.second == shared_x.first) shared_x = {shared_x.first - 0.5, shared_x.second + 0.5};
  const double max_legend = *std::max_element(legend_w.begin(), legend_w.end());

  Layout L;
  const double top0 = f.title.empty() ? kMarginTop : kMarginTop + kTitleH;
  double left = 0;
  for (std::size_t p = 0; p < f.panels.size(); ++p) {
    const Panel& P = f.panels[p];
    PanelLayout pl{};
    const std::string what = where(f, p, nullptr);
    if (!side) {
      pl.left = kMarginLeft;
      pl.top = top0 + p * (f.panel_height_px + kPanelGap);
      pl.width = f.width_px - kMarginLeft - kMarginRight - legend_space(max_legend);
      if (pl.width < 50) throw PlotError("figure '" + f.title + "': legend labels leave no room for the plot");
      std::tie(pl.x_lo, pl.x_hi) = shared_x;
      pl.x_labels = p + 1 == f.panels.size();
    } else {
      pl.left = left + kMarginLeft;
      pl.top = top0;
      pl.width = f.panel_height_px;
      left = pl.left + pl.width + kMarginRight + legend_space(legend_w[p]);
      Range x = x_data[p];
      if (P.x_range) x = check_range(*P.x_range, what + " x");
      else x = padded(x);
      std::tie(pl.x_lo, pl.x_hi) = x;
      pl.x_labels = true;
    }
    pl.height = f.panel_height_px;
    if (P.y_range) {
      std::tie(pl.y_lo, pl.y_hi) = check_range(*P.y_range, what + " y");
    } else if (side && P.equal_axes) {
      const Range u{std::min(x_data[p].first, y_data[p].first), std::max(x_data[p].second, y_data[p].second)};
      std::tie(pl.y_lo, pl.y_hi) = padded(u);
      if (!P.x_range) std::tie(pl.x_lo, pl.x_hi) = std::pair{pl.y_lo, pl.y_hi};
    } else {
      std::tie(pl.y_lo, pl.y_hi) = padded(y_data[p]);
    }
    const Ticks yt = nice_ticks(pl.y_lo, pl.y_hi, kYTicks);
    pl.y_ticks = yt.values, pl.y_step = yt.step;
    const Ticks xt = nice_ticks(pl.x_lo, pl.x_hi, side ? kYTicks : kXTicks);
    pl.x_ticks = xt.values, pl.x_step = xt.step;
    L.panels.push_back(pl);
  }
  L.width = side ? static_cast<int>(std::ceil(left)) : f.width_px;
  double bottom = 0;
  for (const auto& pl : L.panels) bottom = std::max(bottom, pl.top + pl.height);
  L.height = static_cast<int>(bottom + kMarginBottom);
  return L;
}

}  // namespace dieselmpc::plot

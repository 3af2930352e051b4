// SVG from the same layout as the PNG: same positions, the viewer's monospace font for text.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "plot/figure.hpp"
#include "plot/font.hpp"
#include "plot/layout_constants.hpp"
#include "plot/polyline.hpp"
#include "plot/ticks.hpp"

namespace dieselmpc::plot {
namespace {

using namespace layout_constants;

std::string esc(std::string_view s) {
  std::string o;
  for (char c : s) {
    if (c == '<') o += "&lt;";
    else if (c == '>') o += "&gt;";
    else if (c == '&') o += "&amp;";
    else if (c == '"') o += "&quot;";
    else o += c;
  }
  return o;
}

std::string n(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.2f", v);
  return b;
}

std::string css(Rgb c) {
  char b[8];
  std::snprintf(b, sizeof b, "#%02x%02x%02x", c.r, c.g, c.b);
  return b;
}

std::string dash_attr(Dash d) {
  return d == Dash::Dashed ? " stroke-dasharray=\"8 6\"" : d == Dash::Dotted ? " stroke-dasharray=\"2.5 3.5\"" : "";
}

std::string marker_svg(double x, double y, const Series& s, const std::string& color) {
  const double h = s.marker_px / 2;
  if (s.marker == Marker::Dot)
    return "<circle cx=\"" + n(x) + "\" cy=\"" + n(y) + "\" r=\"" + n(h) + "\" fill=\"" + color + "\"/>";
  return "<path d=\"M" + n(x - h) + ' ' + n(y - h) + 'L' + n(x + h) + ' ' + n(y + h) + 'M' + n(x - h) + ' ' +
         n(y + h) + 'L' + n(x + h) + ' ' + n(y - h) + "\" stroke=\"" + color + "\" stroke-width=\"1.5\"/>";
}

}  // namespace

std::string to_svg(const Figure& f) {
  const Layout L = layout(f);
  std::ostringstream o;
  const int fs = 7 * kTextScale + 2;
  o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << L.width << "\" height=\"" << L.height
    << "\" viewBox=\"0 0 " << L.width << ' ' << L.height << "\" font-family=\"monospace\" font-size=\"" << fs
    << "\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  if (!f.title.empty())
    o << "<text x=\"" << n(L.width / 2.0) << "\" y=\"" << n(kMarginTop + 20) << "\" text-anchor=\"middle\" font-size=\""
      << 7 * kTitleScale + 2 << "\">" << esc(f.title) << "</text>\n";
  for (std::size_t p = 0; p < L.panels.size(); ++p) {
    const PanelLayout& pl = L.panels[p];
    const Panel& P = f.panels[p];
    const double bottom = pl.top + pl.height, right = pl.left + pl.width;
    o << "<g>\n<clipPath id=\"clip" << p << "\"><rect x=\"" << n(pl.left) << "\" y=\"" << n(pl.top) << "\" width=\""
      << n(pl.width) << "\" height=\"" << n(pl.height) << "\"/></clipPath>\n";
    for (double t : pl.x_ticks) {
      const double x = L.px(p, t);
      o << "<line x1=\"" << n(x) << "\" y1=\"" << n(pl.top) << "\" x2=\"" << n(x) << "\" y2=\"" << n(bottom + 5)
        << "\" stroke=\"#e1e1e1\"/>\n";
      if (pl.x_labels)
        o << "<text x=\"" << n(x) << "\" y=\"" << n(bottom + 24) << "\" text-anchor=\"middle\">"
          << tick_label(t, pl.x_step) << "</text>\n";
    }
    for (double v : pl.y_ticks) {
      const double y = L.py(p, v);
      o << "<line x1=\"" << n(pl.left - 5) << "\" y1=\"" << n(y) << "\" x2=\"" << n(right) << "\" y2=\"" << n(y)
        << "\" stroke=\"#e1e1e1\"/>\n<text x=\"" << n(pl.left - 9) << "\" y=\"" << n(y + 5)
        << "\" text-anchor=\"end\">" << tick_label(v, pl.y_step) << "</text>\n";
    }
    if (!P.y_label.empty()) {
      const double cx = pl.left - kMarginLeft + 22, cy = pl.top + pl.height / 2;
      o << "<text x=\"" << n(cx) << "\" y=\"" << n(cy) << "\" text-anchor=\"middle\" transform=\"rotate(-90 " << n(cx)
        << ' ' << n(cy) << ")\">" << esc(P.y_label) << "</text>\n";
    }
    const std::string& x_label = P.x_label.empty() ? f.x_label : P.x_label;
    if (pl.x_labels && !x_label.empty())
      o << "<text x=\"" << n(pl.left + pl.width / 2) << "\" y=\"" << n(bottom + 50) << "\" text-anchor=\"middle\">"
        << esc(x_label) << "</text>\n";
    if (P.identity_line) {
      const double lo = std::max(pl.x_lo, pl.y_lo), hi = std::min(pl.x_hi, pl.y_hi);
      if (hi > lo)
        o << "<line x1=\"" << n(L.px(p, lo)) << "\" y1=\"" << n(L.py(p, lo)) << "\" x2=\"" << n(L.px(p, hi))
          << "\" y2=\"" << n(L.py(p, hi)) << "\" stroke=\"#969696\" stroke-width=\"1.5\"/>\n";
    }
    for (const RefLine& r : P.ref_lines) {
      const double y = L.py(p, r.y);
      o << "<line x1=\"" << n(pl.left) << "\" y1=\"" << n(y) << "\" x2=\"" << n(right) << "\" y2=\"" << n(y)
        << "\" stroke=\"" << css(r.color) << "\" stroke-width=\"2\"" << dash_attr(r.dash) << " clip-path=\"url(#clip"
        << p << ")\"/>\n";
    }
    for (std::size_t k = 0; k < P.series.size(); ++k) {
      const Series& s = P.series[k];
      const std::string style = "\" fill=\"none\" stroke=\"" + css(s.color.value_or(palette(k))) +
                                "\" stroke-width=\"" + n(s.width_px) + "\"" + dash_attr(s.dash) +
                                " stroke-linejoin=\"round\" stroke-linecap=\"round\" clip-path=\"url(#clip" +
                                std::to_string(p) + ")\"/>\n";
      if (s.line)
        for (const auto& run : detail::pixel_runs(L, p, s)) {
          o << "<polyline points=\"";
          for (std::size_t i = 0; i < run.size(); ++i) o << (i ? " " : "") << n(run[i].first) << ',' << n(run[i].second);
          o << style;
        }
      if (s.marker != Marker::None) {
        const std::string c = css(s.color.value_or(palette(k)));
        o << "<g clip-path=\"url(#clip" << p << ")\">";
        for (std::size_t i = 0; i < s.t.size(); ++i)
          if (std::isfinite(s.t[i]) && std::isfinite(s.y[i])) o << marker_svg(L.px(p, s.t[i]), L.py(p, s.y[i]), s, c);
        o << "</g>\n";
      }
    }
    o << "<rect x=\"" << n(pl.left) << "\" y=\"" << n(pl.top) << "\" width=\"" << n(pl.width) << "\" height=\""
      << n(pl.height) << "\" fill=\"none\" stroke=\"black\"/>\n";
    if (!P.title.empty())
      o << "<text x=\"" << n(pl.left + 8) << "\" y=\"" << n(pl.top + 22) << "\">" << esc(P.title) << "</text>\n";
    double ly = pl.top + 4;
    const double lx = right + kLegendPad;
    auto entry = [&](const std::string& label, Rgb c, Dash d, double w, const Series* s) {
      if (label.empty()) return;
      const double yc = ly + kLegendRowH / 2;
      if (!s || s->line)
        o << "<line x1=\"" << n(lx) << "\" y1=\"" << n(yc) << "\" x2=\"" << n(lx + kLegendSample) << "\" y2=\""
          << n(yc) << "\" stroke=\"" << css(c) << "\" stroke-width=\"" << n(w) << "\"" << dash_attr(d) << "/>\n";
      if (s && s->marker != Marker::None) o << marker_svg(lx + kLegendSample / 2, yc, *s, css(c));
      o << "<text x=\""
        << n(lx + kLegendSample + kLegendPad) << "\" y=\"" << n(yc + 5) << "\">" << esc(label) << "</text>\n";
      ly += kLegendRowH;
    };
    for (std::size_t k = 0; k < P.series.size(); ++k)
      entry(P.series[k].label, P.series[k].color.value_or(palette(k)), P.series[k].dash, P.series[k].width_px,
            &P.series[k]);
    for (const RefLine& r : P.ref_lines) entry(r.label, r.color, r.dash, 2.0, nullptr);
    o << "</g>\n";
  }
  o << "</svg>\n";
  return o.str();
}

}  // namespace dieselmpc::plot

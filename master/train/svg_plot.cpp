#include "train/svg_plot.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

namespace dieselmpc::train {
namespace {

std::string esc(const std::string& s) {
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

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1f", v);
  return b;
}

std::string tick_label(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.4g", v);
  return b;
}

// A "nice" step (1, 2 or 5 times a power of ten) giving about `n` ticks over the span.
double nice_step(double span, int n) {
  const double raw = span / n;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  const double m = raw / p;
  return (m < 1.5 ? 1.0 : m < 3.5 ? 2.0 : m < 7.5 ? 5.0 : 10.0) * p;
}

}  // namespace

std::string scatter_svg(const std::vector<ScatterPanel>& panels, const std::string& title) {
  const double pw = 420, ph = 420, ml = 70, mr = 20, mt = 50, mb = 60;
  const double W = panels.size() * (pw + ml + mr), H = ph + mt + mb;
  std::ostringstream o;
  o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << num(W) << "\" height=\"" << num(H)
    << "\" viewBox=\"0 0 " << num(W) << ' ' << num(H) << "\" font-family=\"sans-serif\" font-size=\"12\">\n";
  o << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  o << "<text x=\"" << num(W / 2) << "\" y=\"20\" text-anchor=\"middle\" font-size=\"15\">" << esc(title) << "</text>\n";
  for (std::size_t p = 0; p < panels.size(); ++p) {
    const auto& P = panels[p];
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (const auto& s : P.series)
      for (std::size_t i = 0; i < s.x.size(); ++i) {
        for (double v : {s.x[i], s.y[i]})
          if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
      }
    if (!(hi > lo)) lo = (std::isfinite(lo) ? lo : 0.0) - 1.0, hi = lo + 2.0;
    const double pad = 0.04 * (hi - lo);
    lo -= pad;
    hi += pad;
    const double x0 = p * (pw + ml + mr) + ml, y0 = mt;
    auto sx = [&](double v) { return x0 + (v - lo) / (hi - lo) * pw; };
    auto sy = [&](double v) { return y0 + ph - (v - lo) / (hi - lo) * ph; };
    o << "<g>\n<rect x=\"" << num(x0) << "\" y=\"" << num(y0) << "\" width=\"" << num(pw) << "\" height=\""
      << num(ph) << "\" fill=\"none\" stroke=\"black\"/>\n";
    const double step = nice_step(hi - lo, 6);
    for (double t = std::ceil(lo / step) * step; t <= hi; t += step) {
      o << "<line x1=\"" << num(sx(t)) << "\" y1=\"" << num(y0) << "\" x2=\"" << num(sx(t)) << "\" y2=\""
        << num(y0 + ph) << "\" stroke=\"#ddd\"/>\n";
      o << "<line x1=\"" << num(x0) << "\" y1=\"" << num(sy(t)) << "\" x2=\"" << num(x0 + pw) << "\" y2=\""
        << num(sy(t)) << "\" stroke=\"#ddd\"/>\n";
      o << "<text x=\"" << num(sx(t)) << "\" y=\"" << num(y0 + ph + 16) << "\" text-anchor=\"middle\">"
        << tick_label(t) << "</text>\n";
      o << "<text x=\"" << num(x0 - 6) << "\" y=\"" << num(sy(t) + 4) << "\" text-anchor=\"end\">" << tick_label(t)
        << "</text>\n";
    }
    o << "<line x1=\"" << num(sx(lo)) << "\" y1=\"" << num(sy(lo)) << "\" x2=\"" << num(sx(hi)) << "\" y2=\""
      << num(sy(hi)) << "\" stroke=\"#888\" stroke-dasharray=\"5,4\"/>\n";
    o << "<text x=\"" << num(x0 + pw / 2) << "\" y=\"" << num(y0 - 8) << "\" text-anchor=\"middle\" font-size=\"14\">"
      << esc(P.title) << "</text>\n";
    o << "<text x=\"" << num(x0 + pw / 2) << "\" y=\"" << num(y0 + ph + 40) << "\" text-anchor=\"middle\">measured "
      << esc(P.axis_label) << "</text>\n";
    o << "<text transform=\"translate(" << num(x0 - 52) << ',' << num(y0 + ph / 2)
      << ") rotate(-90)\" text-anchor=\"middle\">predicted " << esc(P.axis_label) << "</text>\n";
    for (std::size_t si = 0; si < P.series.size(); ++si) {
      const auto& s = P.series[si];
      o << "<g fill=\"" << esc(s.color) << "\" stroke=\"" << esc(s.color) << "\" fill-opacity=\"0.5\">\n";
      for (std::size_t i = 0; i < s.x.size(); ++i) {
        if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
        const double cx = sx(s.x[i]), cy = sy(s.y[i]);
        if (s.cross)
          o << "<path d=\"M" << num(cx - 3) << ' ' << num(cy - 3) << "l6 6m-6 0l6-6\" fill=\"none\"/>\n";
        else
          o << "<circle cx=\"" << num(cx) << "\" cy=\"" << num(cy) << "\" r=\"1.8\" stroke=\"none\"/>\n";
      }
      o << "</g>\n";
      const double ly = y0 + 16 + 16 * si;
      if (s.cross)
        o << "<path d=\"M" << num(x0 + 8) << ' ' << num(ly - 8) << "l8 8m-8 0l8-8\" stroke=\"" << esc(s.color)
          << "\" fill=\"none\"/>";
      else
        o << "<circle cx=\"" << num(x0 + 12) << "\" cy=\"" << num(ly - 4) << "\" r=\"4\" fill=\"" << esc(s.color) << "\"/>";
      o << "<text x=\"" << num(x0 + 22) << "\" y=\"" << num(ly) << "\">" << esc(s.label) << "</text>\n";
    }
    o << "</g>\n";
  }
  o << "</svg>\n";
  return o.str();
}

}  // namespace dieselmpc::train

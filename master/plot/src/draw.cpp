// One drawing routine for every format: cairo draws the layout onto an image (PNG), SVG or PDF
// surface. Lines are anti-aliased by cairo; 1 px rules (grid, ticks, frame) sit on pixel centres
// so that they stay crisp in the raster.
#include <algorithm>
#include <cmath>
#include <memory>
#include <string>

#include <cairo-pdf.h>
#include <cairo-svg.h>
#include <cairo.h>

#include "dieselmpc/plot/figure.hpp"
#include "layout_constants.hpp"
#include "dieselmpc/plot/polyline.hpp"
#include "dieselmpc/plot/text.hpp"
#include "dieselmpc/plot/ticks.hpp"

namespace dieselmpc::plot {
namespace {

using namespace layout_constants;

constexpr Rgb kBlack{0, 0, 0}, kGrid{225, 225, 225}, kText{20, 20, 20}, kIdentity{150, 150, 150};

using SurfacePtr = std::unique_ptr<cairo_surface_t, decltype(&cairo_surface_destroy)>;
using ContextPtr = std::unique_ptr<cairo_t, decltype(&cairo_destroy)>;

void set_colour(cairo_t* cr, Rgb c) { cairo_set_source_rgb(cr, c.r / 255.0, c.g / 255.0, c.b / 255.0); }

// The centre of the pixel row/column containing v: a 1 px rule there covers exactly one pixel.
double crisp(double v) { return std::floor(v) + 0.5; }

void rule(cairo_t* cr, double x0, double y0, double x1, double y1, Rgb c) {
  set_colour(cr, c);
  cairo_set_line_width(cr, 1);
  cairo_set_dash(cr, nullptr, 0, 0);
  cairo_set_line_cap(cr, CAIRO_LINE_CAP_SQUARE);
  cairo_move_to(cr, x0, y0);
  cairo_line_to(cr, x1, y1);
  cairo_stroke(cr);
}

void set_stroke(cairo_t* cr, Rgb c, double width, Dash dash) {
  set_colour(cr, c);
  cairo_set_line_width(cr, width);
  cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
  static constexpr double kDashed[] = {8, 6}, kDotted[] = {2.5, 3.5};
  if (dash == Dash::Solid) {
    cairo_set_dash(cr, nullptr, 0, 0);
    cairo_set_line_cap(cr, CAIRO_LINE_CAP_ROUND);
  } else {
    cairo_set_dash(cr, dash == Dash::Dashed ? kDashed : kDotted, 2, 0);
    cairo_set_line_cap(cr, CAIRO_LINE_CAP_BUTT);  // round caps would fill the gaps
  }
}

// Each run is its own stroke, so a gap in the data is a gap in every output format.
void stroke_runs(cairo_t* cr, const std::vector<detail::Run>& runs) {
  for (const auto& run : runs) {
    cairo_move_to(cr, run[0].first, run[0].second);
    if (run.size() == 1) cairo_line_to(cr, run[0].first, run[0].second);  // a lone point: a round dot
    for (std::size_t i = 1; i < run.size(); ++i) cairo_line_to(cr, run[i].first, run[i].second);
    cairo_stroke(cr);
  }
}

void marker(cairo_t* cr, double x, double y, const Series& s, Rgb c) {
  const double h = s.marker_px / 2;
  set_colour(cr, c);
  if (s.marker == Marker::Dot) {
    cairo_new_sub_path(cr);
    cairo_arc(cr, x, y, h, 0, 2 * M_PI);
    cairo_fill(cr);
  } else {
    cairo_set_line_width(cr, 1.5);
    cairo_set_dash(cr, nullptr, 0, 0);
    cairo_set_line_cap(cr, CAIRO_LINE_CAP_ROUND);
    cairo_move_to(cr, x - h, y - h);
    cairo_line_to(cr, x + h, y + h);
    cairo_move_to(cr, x - h, y + h);
    cairo_line_to(cr, x + h, y - h);
    cairo_stroke(cr);
  }
}

enum class Align { Left, Centre, Right };

// Text with its baseline at y; x is its left end, centre or right end.
void text(cairo_t* cr, double x, double y, const std::string& s, double size_px, Align align, bool vertical = false) {
  if (s.empty()) return;
  detail::use_font(cr, size_px);
  set_colour(cr, kText);
  cairo_text_extents_t e;
  cairo_text_extents(cr, s.c_str(), &e);
  const double shift = align == Align::Left ? 0 : align == Align::Centre ? e.x_advance / 2 : e.x_advance;
  cairo_save(cr);
  cairo_translate(cr, x, y);
  if (vertical) cairo_rotate(cr, -M_PI / 2);  // reads bottom to top
  cairo_move_to(cr, -shift, 0);
  cairo_show_text(cr, s.c_str());
  cairo_restore(cr);
}

void draw(cairo_t* cr, const Figure& f, const Layout& L) {
  set_colour(cr, {255, 255, 255});
  cairo_paint(cr);
  text(cr, L.width / 2.0, kMarginTop + 20, f.title, kTitlePx, Align::Centre);

  for (std::size_t p = 0; p < L.panels.size(); ++p) {
    const PanelLayout& pl = L.panels[p];
    const Panel& P = f.panels[p];
    const double left = pl.left, top = pl.top, right = pl.left + pl.width, bottom = pl.top + pl.height;
    for (double t : pl.x_ticks) {
      const double x = crisp(L.px(p, t));
      rule(cr, x, crisp(top), x, crisp(bottom), kGrid);
      rule(cr, x, crisp(bottom), x, crisp(bottom) + 5, kBlack);
      if (pl.x_labels) text(cr, x, bottom + 24, tick_label(t, pl.x_step), kTextPx, Align::Centre);
    }
    for (double v : pl.y_ticks) {
      const double y = crisp(L.py(p, v));
      rule(cr, crisp(left), y, crisp(right), y, kGrid);
      rule(cr, crisp(left) - 5, y, crisp(left), y, kBlack);
      text(cr, left - 9, y + 5, tick_label(v, pl.y_step), kTextPx, Align::Right);
    }
    text(cr, left - kMarginLeft + 22, top + pl.height / 2, P.y_label, kTextPx, Align::Centre, true);
    const std::string& x_label = P.x_label.empty() ? f.x_label : P.x_label;
    if (pl.x_labels) text(cr, left + pl.width / 2, bottom + 50, x_label, kTextPx, Align::Centre);

    // The data, clipped to the inside of the frame.
    cairo_save(cr);
    cairo_rectangle(cr, left, top, pl.width, pl.height);
    cairo_clip(cr);
    if (P.identity_line) {
      const double lo = std::max(pl.x_lo, pl.y_lo), hi = std::min(pl.x_hi, pl.y_hi);
      if (hi > lo) {
        set_stroke(cr, kIdentity, 1.5, Dash::Solid);
        stroke_runs(cr, {{{L.px(p, lo), L.py(p, lo)}, {L.px(p, hi), L.py(p, hi)}}});
      }
    }
    for (const RefLine& r : P.ref_lines) {
      set_stroke(cr, r.color, 2.0, r.dash);
      stroke_runs(cr, {{{left, L.py(p, r.y)}, {right, L.py(p, r.y)}}});
    }
    for (std::size_t k = 0; k < P.series.size(); ++k) {
      const Series& s = P.series[k];
      const Rgb c = s.color.value_or(palette(k));
      if (s.line) {
        set_stroke(cr, c, s.width_px, s.dash);
        stroke_runs(cr, detail::pixel_runs(L, p, s));
      }
      if (s.marker != Marker::None)
        for (std::size_t i = 0; i < s.t.size(); ++i)
          if (std::isfinite(s.t[i]) && std::isfinite(s.y[i])) marker(cr, L.px(p, s.t[i]), L.py(p, s.y[i]), s, c);
    }
    cairo_restore(cr);

    // The frame on top of the data.
    set_colour(cr, kBlack);
    cairo_set_line_width(cr, 1);
    cairo_set_dash(cr, nullptr, 0, 0);
    cairo_rectangle(cr, crisp(left), crisp(top), crisp(right) - crisp(left), crisp(bottom) - crisp(top));
    cairo_stroke(cr);
    text(cr, left + 8, top + 22, P.title, kTextPx, Align::Left);

    // The legend, right of the plot area.
    double ly = top + 4;
    const double lx = right + kLegendPad;
    auto entry = [&](const std::string& label, Rgb c, Dash d, double w, const Series* s) {
      if (label.empty()) return;
      const double yc = ly + kLegendRowH / 2;
      if (!s || s->line) {
        set_stroke(cr, c, w, d);
        stroke_runs(cr, {{{lx, yc}, {lx + kLegendSample, yc}}});
      }
      if (s && s->marker != Marker::None) marker(cr, lx + kLegendSample / 2, yc, *s, c);
      text(cr, lx + kLegendSample + kLegendPad, yc + 5, label, kTextPx, Align::Left);
      ly += kLegendRowH;
    };
    for (std::size_t k = 0; k < P.series.size(); ++k)
      entry(P.series[k].label, P.series[k].color.value_or(palette(k)), P.series[k].dash, P.series[k].width_px,
            &P.series[k]);
    for (const RefLine& r : P.ref_lines) entry(r.label, r.color, r.dash, 2.0, nullptr);
  }
}

void check(cairo_status_t status, const std::string& what) {
  if (status != CAIRO_STATUS_SUCCESS) throw PlotError(what + ": " + cairo_status_to_string(status));
}

// Draws onto `surface` and finishes it (a vector surface writes its document then).
void draw_and_finish(cairo_surface_t* surface, const Figure& f, const Layout& L, const std::string& what) {
  check(cairo_surface_status(surface), what);
  ContextPtr cr(cairo_create(surface), cairo_destroy);
  draw(cr.get(), f, L);
  check(cairo_status(cr.get()), what);
  cr.reset();
  cairo_surface_finish(surface);
  check(cairo_surface_status(surface), what);
}

SurfacePtr raster(const Figure& f, const Layout& L) {
  SurfacePtr surface(cairo_image_surface_create(CAIRO_FORMAT_RGB24, L.width, L.height), cairo_surface_destroy);
  check(cairo_surface_status(surface.get()), "figure '" + f.title + "'");
  ContextPtr cr(cairo_create(surface.get()), cairo_destroy);
  draw(cr.get(), f, L);
  check(cairo_status(cr.get()), "figure '" + f.title + "'");
  cairo_surface_flush(surface.get());
  return surface;
}

// Cairo's image data (native-endian 32-bit xRGB or premultiplied ARGB) as RGB composited over white.
Image to_image(cairo_surface_t* surface) {
  const int w = cairo_image_surface_get_width(surface), h = cairo_image_surface_get_height(surface);
  const int stride = cairo_image_surface_get_stride(surface);
  const bool alpha = cairo_image_surface_get_format(surface) == CAIRO_FORMAT_ARGB32;
  const unsigned char* data = cairo_image_surface_get_data(surface);
  Image img(w, h);
  for (int y = 0; y < h; ++y) {
    const auto* row = reinterpret_cast<const std::uint32_t*>(data + static_cast<std::ptrdiff_t>(y) * stride);
    for (int x = 0; x < w; ++x) {
      const std::uint32_t px = row[x];
      const unsigned a = alpha ? px >> 24 : 255u;
      auto over_white = [a](unsigned premultiplied) { return static_cast<std::uint8_t>(premultiplied + 255u - a); };
      const std::size_t i = (static_cast<std::size_t>(y) * w + x) * 3;
      img.rgb[i] = over_white(px >> 16 & 0xFF), img.rgb[i + 1] = over_white(px >> 8 & 0xFF),
      img.rgb[i + 2] = over_white(px & 0xFF);
    }
  }
  return img;
}

cairo_status_t append_to_string(void* closure, const unsigned char* data, unsigned int length) {
  static_cast<std::string*>(closure)->append(reinterpret_cast<const char*>(data), length);
  return CAIRO_STATUS_SUCCESS;
}

}  // namespace

Image::Image(int w, int h, Rgb fill) : width(w), height(h) {
  if (w <= 0 || h <= 0) throw PlotError("image: size " + std::to_string(w) + "x" + std::to_string(h) + " is not positive");
  rgb.resize(static_cast<std::size_t>(w) * h * 3);
  for (std::size_t i = 0; i < rgb.size(); i += 3) rgb[i] = fill.r, rgb[i + 1] = fill.g, rgb[i + 2] = fill.b;
}

Rgb Image::at(int x, int y) const {
  if (x < 0 || y < 0 || x >= width || y >= height)
    throw PlotError("image: pixel (" + std::to_string(x) + ", " + std::to_string(y) + ") is outside " +
                    std::to_string(width) + "x" + std::to_string(height));
  const std::size_t i = (static_cast<std::size_t>(y) * width + x) * 3;
  return {rgb[i], rgb[i + 1], rgb[i + 2]};
}

Image read_png(const std::filesystem::path& file) {
  SurfacePtr surface(cairo_image_surface_create_from_png(file.c_str()), cairo_surface_destroy);
  check(cairo_surface_status(surface.get()), "read_png: " + file.string());
  cairo_surface_flush(surface.get());
  return to_image(surface.get());
}

Image render(const Figure& f) {
  const SurfacePtr surface = raster(f, layout(f));
  return to_image(surface.get());
}

std::string to_svg(const Figure& f) {
  const Layout L = layout(f);
  std::string svg;
  SurfacePtr surface(cairo_svg_surface_create_for_stream(append_to_string, &svg, L.width, L.height),
                     cairo_surface_destroy);
  cairo_svg_surface_set_document_unit(surface.get(), CAIRO_SVG_UNIT_PX);
  draw_and_finish(surface.get(), f, L, "to_svg: figure '" + f.title + "'");
  return svg;
}

void save_png(const Figure& f, const std::filesystem::path& file) {
  const SurfacePtr surface = raster(f, layout(f));
  check(cairo_surface_write_to_png(surface.get(), file.c_str()), "save_png: " + file.string());
}

void save_svg(const Figure& f, const std::filesystem::path& file) {
  const Layout L = layout(f);
  SurfacePtr surface(cairo_svg_surface_create(file.c_str(), L.width, L.height), cairo_surface_destroy);
  cairo_svg_surface_set_document_unit(surface.get(), CAIRO_SVG_UNIT_PX);
  draw_and_finish(surface.get(), f, L, "save_svg: " + file.string());
}

void save_pdf(const Figure& f, const std::filesystem::path& file) {
  const Layout L = layout(f);  // 1 px of the layout = 1 pt on the page
  SurfacePtr surface(cairo_pdf_surface_create(file.c_str(), L.width, L.height), cairo_surface_destroy);
  draw_and_finish(surface.get(), f, L, "save_pdf: " + file.string());
}

}  // namespace dieselmpc::plot

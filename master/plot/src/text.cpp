#include "dieselmpc/plot/text.hpp"

#include <memory>
#include <string>

namespace dieselmpc::plot::detail {

void use_font(cairo_t* cr, double size_px) {
  cairo_select_font_face(cr, kFontFamily, CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, size_px);
}

double text_width(std::string_view text, double size_px) {
  // Measured on a 1x1 scratch surface: text extents depend on the font only, not on the target.
  std::unique_ptr<cairo_surface_t, decltype(&cairo_surface_destroy)> surface(
      cairo_image_surface_create(CAIRO_FORMAT_ARGB32, 1, 1), cairo_surface_destroy);
  std::unique_ptr<cairo_t, decltype(&cairo_destroy)> cr(cairo_create(surface.get()), cairo_destroy);
  use_font(cr.get(), size_px);
  const std::string s(text);
  cairo_text_extents_t e;
  cairo_text_extents(cr.get(), s.c_str(), &e);
  return e.x_advance;
}

}  // namespace dieselmpc::plot::detail

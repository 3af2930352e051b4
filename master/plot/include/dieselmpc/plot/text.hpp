// The figures' font: "DejaVu Sans" (Debian fonts-dejavu-core, scripts/setup.sh) through cairo's toy
// font API, which asks fontconfig for the family; fontconfig substitutes its default sans-serif
// face when DejaVu is not installed. The family actually used is embedded by name in PDF output.
#pragma once

#include <string_view>

#include <cairo.h>

namespace dieselmpc::plot::detail {

inline constexpr const char* kFontFamily = "DejaVu Sans";

// Selects the figures' font at `size_px` on `cr`.
void use_font(cairo_t* cr, double size_px);
// Advance width of `text` (UTF-8) in the figures' font at `size_px`.
double text_width(std::string_view text, double size_px);

}  // namespace dieselmpc::plot::detail

// Sizes (pixels) of the layout, shared by every output format so that PNG, SVG and PDF draw the same figure.
#pragma once

namespace dieselmpc::plot::layout_constants {
inline constexpr double kTextPx = 15;     // font size of labels, ticks and legends (text.hpp: the font)
inline constexpr double kTitlePx = 22;    // font size of the figure title
inline constexpr double kMarginLeft = 110, kMarginRight = 16, kMarginTop = 14, kMarginBottom = 64;
inline constexpr double kTitleH = 36, kPanelGap = 22;
inline constexpr double kLegendSample = 30, kLegendPad = 8, kLegendRowH = 22;
inline constexpr int kXTicks = 8, kYTicks = 5;
}  // namespace dieselmpc::plot::layout_constants

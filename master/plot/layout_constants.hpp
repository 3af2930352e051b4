// Sizes (pixels) shared by the PNG and SVG writers so that both draw the same figure.
#pragma once

namespace dieselmpc::plot::layout_constants {
inline constexpr int kTextScale = 2;      // bitmap font scale for labels: 12 px advance, 14 px caps
inline constexpr int kTitleScale = 3;
inline constexpr double kMarginLeft = 110, kMarginRight = 16, kMarginTop = 14, kMarginBottom = 64;
inline constexpr double kTitleH = 36, kPanelGap = 22;
inline constexpr double kLegendSample = 30, kLegendPad = 8, kLegendRowH = 22;
inline constexpr int kXTicks = 8, kYTicks = 5;
}  // namespace dieselmpc::plot::layout_constants

// The built-in bitmap font: 5x7 glyphs (lowercase descenders and '_' two rows below the baseline) for
// printable ASCII, drawn from a glyph table written for this project. A bitmap font keeps the PNG
// writer free of any font file or library; code points outside ASCII render as '?'.
#pragma once

#include <array>
#include <cstdint>
#include <string_view>

namespace dieselmpc::plot::font {

inline constexpr int kGlyphW = 5;     // pixels per glyph column at scale 1
inline constexpr int kGlyphRows = 9;  // 7 above the baseline + 2 descender rows
inline constexpr int kAdvance = 6;    // horizontal advance at scale 1
inline constexpr int kLineH = 10;     // line height at scale 1 (the 7-row cap height + descenders + gap)

// Rows top to bottom; bit 4 is the leftmost column.
using Glyph = std::array<std::uint8_t, kGlyphRows>;

const Glyph& glyph(char c);
// Width in pixels of `text` at `scale` (characters advance by kAdvance; a UTF-8 sequence counts once).
int text_width(std::string_view text, int scale);

}  // namespace dieselmpc::plot::font

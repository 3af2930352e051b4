// A figure description for time plots like the paper's Figs 3-10: one or more panels stacked over a
// shared time axis, each with several line series (distinct colours, a legend), nice ticks, an
// optional horizontal reference line (e.g. the soot limit) and a title. The same description renders
// through cairo (anti-aliased lines, the font of text.hpp) to PNG, SVG and PDF from one drawing routine.
//
// Data rules: a non-finite value (NaN, inf) in t or y ends the line there and it restarts at the
// next finite point, so gaps show as gaps. A series with no finite point, mismatched t/y lengths, a
// panel without series or a figure without panels throw PlotError naming figure, panel and series.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "dieselmpc/plot/image.hpp"

namespace dieselmpc::plot {

enum class Dash { Solid, Dashed, Dotted };
enum class Marker { None, Dot, Cross };
// Stacked: panels above each other over one shared x (time) axis. SideBySide: square panels in a row,
// each with its own x axis (e.g. predicted-vs-measured scatter panels).
enum class Arrangement { Stacked, SideBySide };

struct Series {
  std::string label;             // legend entry; empty = not in the legend
  std::vector<double> t, y;
  std::optional<Rgb> color;      // default: the palette colour of the series' position in its panel
  Dash dash = Dash::Solid;
  double width_px = 2.0;
  bool line = true;              // false: markers only (scatter)
  Marker marker = Marker::None;
  double marker_px = 5.0;        // marker size (diameter / cross width)
};

struct RefLine {
  double y = 0;
  std::string label;             // legend entry, e.g. "soot limit"
  Rgb color{200, 0, 0};
  Dash dash = Dash::Dashed;
};

struct Panel {
  std::string title;             // e.g. "(a) NOx"; drawn inside the top-left corner of the panel
  std::string y_label;           // e.g. "NOx [ppm]"
  std::vector<Series> series;
  std::vector<RefLine> ref_lines;
  std::optional<std::pair<double, double>> y_range;  // default: the data (and ref lines), nice-rounded
  // SideBySide only: this panel's x label (default Figure::x_label) and x range (default its data).
  std::string x_label;
  std::optional<std::pair<double, double>> x_range;
  bool equal_axes = false;       // SideBySide: x and y share one range (predicted vs measured)
  bool identity_line = false;    // draw y = x (grey), e.g. the perfect-prediction line
};

struct Figure {
  std::string title;
  std::string x_label = "time [s]";
  std::vector<Panel> panels;
  std::optional<std::pair<double, double>> x_range;  // Stacked: default the finite t range of all series
  Arrangement arrangement = Arrangement::Stacked;
  int width_px = 1000;           // Stacked; SideBySide derives the width from the square panels
  int panel_height_px = 260;
};

// Distinct colours for series 0, 1, 2, ... (cycled).
Rgb palette(std::size_t index);

// Where everything goes, shared by every output format (pixel coordinates, y down; 1 px = 1 pt in PDF).
struct PanelLayout {
  double left, top, width, height;   // the plot area
  double x_lo, x_hi, x_step;
  std::vector<double> x_ticks;
  bool x_labels;                     // tick labels and x label under this panel
  double y_lo, y_hi;
  std::vector<double> y_ticks;
  double y_step;
};
struct Layout {
  int width, height;
  std::vector<PanelLayout> panels;
  double px(std::size_t panel, double t) const {
    const auto& p = panels[panel];
    return p.left + (t - p.x_lo) / (p.x_hi - p.x_lo) * p.width;
  }
  double py(std::size_t panel, double y) const {
    const auto& p = panels[panel];
    return p.top + p.height - (y - p.y_lo) / (p.y_hi - p.y_lo) * p.height;
  }
};
// Checks the figure (see the data rules above) and computes its layout.
Layout layout(const Figure& figure);

// The figure as an RGB raster of layout(figure).width x height pixels (what save_png writes).
Image render(const Figure& figure);
// The figure as an SVG document (text as glyph outlines, so it looks the same in every viewer).
std::string to_svg(const Figure& figure);
// Files; each throws PlotError naming the file when it cannot be written.
void save_png(const Figure& figure, const std::filesystem::path& file);
void save_svg(const Figure& figure, const std::filesystem::path& file);
void save_pdf(const Figure& figure, const std::filesystem::path& file);  // one page, vector, font embedded

}  // namespace dieselmpc::plot

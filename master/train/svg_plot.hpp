// A minimal SVG writer for predicted-vs-measured scatter plots: one panel per output, a y = x line,
// one colour and marker per series. SVG because it needs no library, stays sharp when zoomed,
// opens in any browser and diffs as text.
#pragma once

#include <string>
#include <vector>

namespace dieselmpc::train {

struct ScatterSeries {
  std::string label;
  std::string color;       // CSS colour, e.g. "#1f77b4"
  bool cross = false;      // x markers instead of dots
  std::vector<double> x;   // measured
  std::vector<double> y;   // predicted
};

struct ScatterPanel {
  std::string title;
  std::string axis_label;  // e.g. "NOx [ppm]"
  std::vector<ScatterSeries> series;
};

// Panels side by side; returns the SVG document.
std::string scatter_svg(const std::vector<ScatterPanel>& panels, const std::string& title);

}  // namespace dieselmpc::train

// A series as pixel-space polylines, shared by the PNG and SVG writers: split at non-finite points
// (gaps), and reduced per pixel column to the first, lowest, highest and last point when time runs
// forward. The reduction draws the same picture (a column's vertical extent and its entry and exit
// points are kept) from ~4 points per column instead of tens: a WHTC at 20 Hz has 36000 samples
// for ~900 columns.
#pragma once

#include <utility>
#include <vector>

#include "dieselmpc/plot/figure.hpp"

namespace dieselmpc::plot::detail {

using Run = std::vector<std::pair<double, double>>;
std::vector<Run> pixel_runs(const Layout& layout, std::size_t panel, const Series& series);

}  // namespace dieselmpc::plot::detail

#include "dieselmpc/plot/polyline.hpp"

#include <algorithm>
#include <cmath>

namespace dieselmpc::plot::detail {
namespace {

Run reduce(const Run& run) {
  for (std::size_t i = 1; i < run.size(); ++i)
    if (run[i].first < run[i - 1].first) return run;  // time going back: draw as given
  Run out;
  std::size_t i = 0;
  while (i < run.size()) {
    const double col = std::floor(run[i].first);
    std::size_t j = i, lo = i, hi = i;
    while (j < run.size() && std::floor(run[j].first) == col) {
      if (run[j].second < run[lo].second) lo = j;
      if (run[j].second > run[hi].second) hi = j;
      ++j;
    }
    std::size_t keep[] = {i, std::min(lo, hi), std::max(lo, hi), j - 1};
    for (std::size_t k = 0; k < 4; ++k)
      if (k == 0 || keep[k] != keep[k - 1]) out.push_back(run[keep[k]]);
    i = j;
  }
  return out;
}

}  // namespace

std::vector<Run> pixel_runs(const Layout& L, std::size_t panel, const Series& s) {
  std::vector<Run> runs(1);
  for (std::size_t i = 0; i < s.t.size(); ++i) {
    if (!std::isfinite(s.t[i]) || !std::isfinite(s.y[i])) {
      if (!runs.back().empty()) runs.emplace_back();
      continue;
    }
    runs.back().emplace_back(L.px(panel, s.t[i]), L.py(panel, s.y[i]));
  }
  if (runs.back().empty()) runs.pop_back();
  for (Run& r : runs) r = reduce(r);
  return runs;
}

}  // namespace dieselmpc::plot::detail

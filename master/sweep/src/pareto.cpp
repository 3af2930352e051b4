#include "dieselmpc/sweep/pareto.hpp"

#include <algorithm>
#include <cmath>

namespace dieselmpc::sweep {

bool dominates(const ParetoPoint& a, const ParetoPoint& b) {
  return a.x <= b.x && a.y <= b.y && (a.x < b.x || a.y < b.y);
}

std::vector<std::size_t> pareto_front(std::span<const ParetoPoint> p) {
  std::vector<std::size_t> idx;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (p[i].feasible && std::isfinite(p[i].x) && std::isfinite(p[i].y)) idx.push_back(i);
  // Sweep in x order (ties by y): a point is on the front when its y is below every y seen at a smaller
  // x, or equals the best y of its own x group and that group's x is not dominated.
  std::stable_sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t b) {
    return p[a].x != p[b].x ? p[a].x < p[b].x : p[a].y < p[b].y;
  });
  std::vector<std::size_t> front;
  double best_y = INFINITY;  // lowest y among points with strictly smaller x
  for (std::size_t k = 0; k < idx.size();) {
    std::size_t e = k;
    while (e < idx.size() && p[idx[e]].x == p[idx[k]].x) ++e;
    const double group_min = p[idx[k]].y;  // sorted by y within the group
    if (group_min < best_y)
      for (std::size_t j = k; j < e && p[idx[j]].y == group_min; ++j) front.push_back(idx[j]);
    best_y = std::min(best_y, group_min);
    k = e;
  }
  return front;
}

}  // namespace dieselmpc::sweep

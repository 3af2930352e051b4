// Pareto-optimal points of two objectives, both minimised (NOx against soot), among the points that
// meet a constraint (the torque deficit). A point dominates another when it is no worse in both
// objectives and better in one; the front is every feasible point no feasible point dominates.
#pragma once

#include <span>
#include <vector>

namespace dieselmpc::sweep {

struct ParetoPoint {
  double x = 0, y = 0;
  bool feasible = true;  // meets the constraint; infeasible points neither join nor shape the front
};

bool dominates(const ParetoPoint& a, const ParetoPoint& b);

// Indices of the front, ordered by x (then y). Points with a non-finite objective are left out.
// Equal points are all on the front (none dominates another).
std::vector<std::size_t> pareto_front(std::span<const ParetoPoint> points);

}  // namespace dieselmpc::sweep

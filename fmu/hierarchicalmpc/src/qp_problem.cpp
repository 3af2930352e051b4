#include "dieselmpc/hierarchicalmpc/qp_problem.hpp"

#include <limits>

namespace dieselmpc::hierarchicalmpc {

void QpProblem::resize(int n, int meq, int m) {
  constexpr double inf = std::numeric_limits<double>::infinity();
  H.setZero(n, n);
  f.setZero(n);
  Aeq.setZero(meq, n);
  beq.setZero(meq);
  A.setZero(m, n);
  lb.setConstant(m, -inf);
  ub.setConstant(m, inf);
  xlb.setConstant(n, -inf);
  xub.setConstant(n, inf);
}

}  // namespace dieselmpc::hierarchicalmpc

#pragma once
// Input policy at the FMU boundary: NaN/Inf is an error; values outside the model's range are clamped, with
// one warning when an input leaves its range (again after it has come back, or when it crosses to the other
// side), not at every step.
#include <array>
#include <string>
#include <vector>

#include "dieselmpc/dieselairpath/model.hpp"

namespace dieselmpc::airpath {

class InputPolicy {
 public:
  explicit InputPolicy(const Parameters& p);

  struct Result {
    Inputs clamped;
    std::vector<std::string> warnings;  // new excursions only
  };
  // Throws InvalidInputError naming the input and the time for NaN/Inf.
  Result apply(const Inputs& raw, double time_s);

  // Excursion state per input (N_e, w_inj, u_egr, u_vgt): -1 below range, 0 inside, +1 above. Part of the
  // unit's state (so a restored FMU warns the same way).
  std::array<int, 4> excursions() const { return excursion_; }
  void set_excursions(const std::array<int, 4>& e) { excursion_ = e; }

 private:
  std::array<double, 4> lo_, hi_;
  std::array<int, 4> excursion_{0, 0, 0, 0};
};

}  // namespace dieselmpc::airpath

#pragma once
// Steady state of the airpath at constant inputs: the equilibrium of the 5 gas/turbo states, found by
// pseudo-transient continuation (damped, scaled Newton whose damping is an implicit-Euler time step that
// grows as the residual falls, so it follows the engine's own transient to the stable equilibrium and turns
// into plain Newton near it). Actuator states are set to their equilibrium (= the commands).
#include <optional>

#include "dieselmpc/dieselairpath/model.hpp"

namespace dieselmpc::airpath {

struct SteadyStateOptions {
  // Convergence: max |balance residual| (dimensionless, see balance_residuals()) below this.
  double tolerance = 1e-11;
  int max_iterations = 400;
  TemperatureModel temperature = TemperatureModel::kFixedPoint;
  // Starting point (e.g. the neighbouring grid point in a sweep); default: a generic guess.
  std::optional<State> initial_guess;
};

struct SteadyStateResult {
  State x;                      // all 8 states, actuator states at the commands
  Signals signals;              // derived signals at x
  std::array<double, 5> residual;  // balance_residuals() at x
  double residual_max;
  int iterations;
  int evaluations;              // model evaluations used
};

// Throws SteadyStateError (naming the inputs, the iteration count and the residual left) when it does not
// converge, InvalidInputError for non-finite inputs. Inputs are saturated to the model's ranges, as in
// the dynamic model. Thread-safe, no allocation in the iteration.
SteadyStateResult solve_steady_state(const Parameters& p, const Inputs& u, const SteadyStateOptions& opt = {});

}  // namespace dieselmpc::airpath

// The network's memory (`train --input-lags`, issue 12 item 3): besides the measured inputs, each of them through
// first-order lags tau y' = x - y, as extra network inputs. The engine's emissions depend on states the inputs do
// not carry at the instant (the intake and exhaust O2 fractions, which follow the EGR valve and the fuel with the
// manifolds' filling); a lagged input is a memory of where the inputs were. The weights file records each as an
// `input_lag NAME SOURCE TAU_S` line, and the EmissionsNN FMU keeps the same lag of its declared inputs.
#pragma once

#include <string>
#include <vector>

#include "dieselmpc/nnweights/weights_file.hpp"
#include "dieselmpc/train/analyser_lag.hpp"

namespace dieselmpc::train {

struct LaggedInput {
  std::string name;    // "<source>_lag<tau>s", tau as its shortest exact text, e.g. u_egr_lag0.3s
  std::string source;  // a measured input
  double tau_s = 0.0;
};

// Per time constant (in the order given), each input (in order); throws on a time constant that is not > 0 and
// finite, or given twice.
std::vector<LaggedInput> lagged_inputs(const std::vector<std::string>& inputs, const std::vector<double>& taus_s);

// The lag of one transient column, row by row, exact for the input linear between rows (nn::first_order_lag_step);
// each segment (the open-loop program, each closed-loop segment) starts settled: y = x at its first row. Throws
// naming the data row where the time does not increase inside a segment.
std::vector<double> lag_column(const std::vector<double>& x, const std::vector<double>& time_s, const Segments& segments,
                               double tau_s);

// The time constants a weights file's `input_lag` lines record, in the order lagged_inputs() writes them (empty:
// no memory). Throws naming the file when the lines are not that pattern (e.g. a hand-made subset), since the
// evaluation re-derives the inputs by it.
std::vector<double> recorded_input_lags(const nn::NetworkWeights& w, const std::string& where);

}  // namespace dieselmpc::train

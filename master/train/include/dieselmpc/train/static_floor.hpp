// The static-map floor (issue 12 item 3, docs/emissionsnn.md "Session 11: the static-map floor"): how well ANY
// static map of a set of inputs could score on a test split, estimated without a network.
//
// The best static map of inputs x is E[truth | x]. It is estimated at every row the test cells need by
// k-nearest-neighbour regression: the mean of the noise-free engine-out truth (`dyno --truth`) of the k nearest
// TRAINING rows in z-scored input space (one GEMM per block of rows, nearest_neighbours()). The cells are then
// computed exactly as the network's test cells: a transient reading against the estimates of its lag window
// through the analysers' taps (lag_filter(), as reading_predictions() does for the network), a steady-state mean
// against the estimate itself, and the MAE's multiple of the raw-sample noise floor sqrt(2/pi) * mean(sd).
// If the truth is a static function of x, the figure falls towards 1x as the data get dense; if it depends on
// a state x does not carry (the intake EGR fraction, which lags the valve), it stays above whatever the density.
//
// The estimator's own bias: kNN averages neighbours that are not at x, so where the data are sparse it adds
// its own interpolation error and OVER-states the floor. The section shows the figure against k and against the
// test row's distance to its nearest training row, and measures that bias on a target that IS a static function
// of the same inputs on the same rows (the evaluated network's own output).
#pragma once

#include <array>
#include <cstddef>
#include <filesystem>
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "dieselmpc/emissionsnn/mlp_inference.hpp"
#include "dieselmpc/train/analyser_lag.hpp"
#include "dieselmpc/train/coverage.hpp"
#include "dieselmpc/train/train_pipeline.hpp"

namespace dieselmpc::train {

// What one floor is measured on: every row of each file (columns = file rows), and the split's rows.
struct StaticFloorData {
  Eigen::MatrixXd ts_target, ss_target;    // outputs x rows: the engine-out value the estimator averages (the truth)
  Eigen::MatrixXd ts_reading, ss_reading;  // outputs x rows: what the cells compare with (the readings)
  std::vector<std::size_t> ts_train, ss_train, ts_test, ss_test;  // file rows
  Segments segments;                       // the transient file's runs (needed with filters)
  std::vector<LagFilter> filters;          // per output; empty: a transient reading is compared with its own row's estimate
  std::vector<std::optional<InjectedNoise>> noise;  // per output; empty optional: no floor
};

// The k_max nearest training rows (reference columns: ts_train, then ss_train) of every row the test cells need:
// the transient test rows and, with filters, every row of their lag windows (`ts_rows`, increasing), and the
// steady-state test rows. A training row in a window does not count itself (its estimate is of the map, not of
// its own truth). `ts_x`, `ss_x`: inputs x rows of each file, z-scored.
struct StaticFloorNeighbours {
  std::vector<std::size_t> ts_rows;
  Neighbours ts, ss;  // of ts_rows; of ss_test
  Eigen::MatrixXd ref, ts_q, ss_q;  // the inputs of the reference columns, of ts_rows and of ss_test (local fits)
};

// How the neighbours' truth becomes the estimate: their plain mean, or (`local_linear`) the value at the query of a
// linear fit over them (ridge 1e-3 of the offsets' mean square on the slopes, clipped to the neighbours' range). The
// mean's bias grows with the neighbours' distance; the local fit removes its first-order part, so it needs k > d + 1.
struct StaticEstimator {
  std::size_t k = 1;
  bool local_linear = false;
  std::string name() const;  // "mean of 4", "local linear over 32"
};
StaticFloorNeighbours static_floor_neighbours(const StaticFloorData& d, const Eigen::MatrixXd& ts_x,
                                              const Eigen::MatrixXd& ss_x, std::size_t k_max);

// The cells for one k: `reading` is one bin over all test rows (n, and per subset [0 transient, 1 steady state]
// and output the MAE against the readings and the floor); `mae_truth` the engine-out estimate against the target.
struct StaticFloorFigures {
  StaticEstimator estimator;
  DistanceBin reading;
  std::array<std::vector<double>, 2> mae_truth;
  double ratio(int subset, std::size_t output) const;  // MAE / floor (NaN without a floor)
  double ratio_sum() const;                            // over the cells with a floor: what picks the best k
};
struct StaticFloor {
  std::vector<StaticFloorFigures> by_k;  // in the order of `estimators`
  std::size_t best = 0;                  // the by_k entry with the smallest ratio_sum (the static map's best case)
  std::vector<double> test_distance;     // per test column (transient first): distance to the nearest training row
  Eigen::MatrixXd test_reading, best_prediction;  // outputs x test columns: readings, best k's reading predictions
};
// Every estimator's k must be at most the neighbours' k_max.
StaticFloor static_floor(const StaticFloorData& d, const StaticFloorNeighbours& nb, const std::vector<StaticEstimator>& estimators);

// The "## Static-map floor" section of `train --evaluate` on prepare_data()'s split `p` of the weights `w`: the floor
// for the measured inputs (what the network sees), the noise-free inputs of the truth files, those plus the truth's
// chi_egr, and the measured inputs plus the measured chi_egr (each when the columns are there), against k and the
// distance, the estimator's bias on the network's own output as the target, and the network's cells beside
// (`net_reading`: reading_predictions() of the test columns). Without a truth file the section says so and
// why (naming the file); a truth file that does not match its dataset is an error naming it.
std::string static_floor_section(const TrainConfig& cfg, const PreparedData& p, const nn::NetworkWeights& w,
                                 nn::MlpInference& inf, const Eigen::MatrixXd& net_reading,
                                 const std::filesystem::path& ts_truth, const std::filesystem::path& ss_truth,
                                 std::ostream& log);

}  // namespace dieselmpc::train

// Training against the analysers' known dynamics (issue 12, docs/emissionsnn.md "Analyser-lag loss").
//
// A time-aligned transient reading is not the engine-out value of its row: the analyser's first-order lag
// (CLD 0.35 s, opacimeter 0.10 s) smooths it, and the alignment (each reading moved earlier by its mean delay,
// rounded down to the sample period) leaves a residual lead of shift - delay (NOx 0.5 - 0.2 = 0.3 s). So the
// aligned reading of row i is y(t_i + shift - delay), y the lagged engine signal. With the network predicting
// the engine-out value e_j at every row, the reading's prediction is a linear filter of those predictions:
//   reading_i = sum_k taps[k] * e_{i + future - k},
// the exact solution of tau y' = e - y for e linear between the samples (the test cell's own input hold,
// emissionsphysics' AnalyserDynamics), truncated after the tail weight falls below a tolerance, the tail added to
// the oldest tap (the signal held before the window, as the cell starts every run in steady state). The taps sum
// to 1, so the filter commutes with the z-score.
//
// The constants are read from the dataset's header, which the test cell writes from its instruments' specs
// (`# sensor NOx [ppm]: ...; delay 0.2 s, lag 0.35 s, ...` and the `# alignment:` line): one source of truth.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "dieselmpc/train/mlp_trainer.hpp"

namespace dieselmpc::train {

struct AnalyserLag {
  double delay_s = 0;          // transport delay
  double time_constant_s = 0;  // first-order lag
  double shift_s = 0;          // how much earlier the aligned reading is written (0: not aligned)
};

// The analyser of `output` as the dataset's header states it; empty when the header has no `sensor` line
// for it. Throws naming the file and the line when a line is there but cannot be read.
std::optional<AnalyserLag> analyser_lag(const std::filesystem::path& dataset, const std::string& output);

struct LagFilter {
  int future = 0;             // samples after row i that the reading depends on (the residual lead)
  std::vector<double> taps;   // taps[k] weighs the engine value of row i + future - k
  long past() const { return static_cast<long>(taps.size()) - 1 - future; }  // samples before row i
};

// The filter at sample period `sample_s`; `tail` is the truncation tolerance (weight left beyond the last tap).
LagFilter lag_filter(const AnalyserLag& a, double sample_s, double tail = 1e-3);

// The transient rows' segments: runs that each start in steady state (the open-loop program, then each
// `--closed-loop` segment, from the header's `# closed loop: from t = T s, N segments of S s` line). Per row,
// the first and the last row of its segment. `time` is the file's time column.
struct Segments {
  std::vector<std::size_t> first, last;
};
Segments transient_segments(const std::filesystem::path& dataset, const std::vector<double>& time);

// The filter applied to a sequence of per-row values (one row of `engine` per output, columns = file rows),
// indices outside a row's segment held at the segment's first / last value.
Eigen::MatrixXd apply_lag(const Eigen::MatrixXd& engine, const std::vector<LagFilter>& filters, const Segments& seg);

// The header-line text that states the filters, for the weights file and the report.
std::string describe_lag(const std::vector<std::string>& outputs, const std::vector<AnalyserLag>& lags,
                         const std::vector<LagFilter>& filters);

// The transient set for training against the lagged prediction: every row of the file in time order (z-scored;
// rows that are not training rows still give the network's prediction that the lag spreads into their
// neighbours' readings), and which rows carry a loss (training) or are validated.
struct LaggedTransient {
  Eigen::MatrixXf X, Y;                      // inputs x rows, outputs x rows (z-scored readings)
  std::vector<std::size_t> train_rows, val_rows;
  Segments segments;
  std::vector<LagFilter> filters;            // per output
  std::size_t block_rows = 64;               // consecutive rows per minibatch
  // Weight of the unlagged comparison (prediction against the same row's reading) added for each transient
  // training row: 0 = the lagged loss alone. The lag passes little of a fast component (the CLD ~9 % at 5 Hz),
  // so the lagged loss leaves fast errors of the engine-out estimate nearly free; this term damps them at the
  // cost of a bias towards the smoothed reading where the lag's gain is below ~sqrt(weight).
  double static_weight = 0.0;
};

// train() with the transient rows' loss taken through the lag: each minibatch is one block of consecutive
// transient rows (with the past() rows before it and future rows after it, inside its segment, as context) and
// the steady-state rows' share (X_static: the steady-state training rows, repeated; no lag, they are means).
// Loss: mean over the minibatch's elements of (lagged prediction - reading)^2 for the block's training rows
// and (prediction - mean)^2 for the static rows; its gradient with respect to the prediction of row j is
// the anticausal filter of the residuals, sum_k taps[k] r_{j - future + k}. Validation: the same loss on the
// validation rows of both sets. Blocks and static rows are shuffled every epoch (RngStream::Shuffle).
// With ts.static_weight w > 0 each transient training row adds w (prediction - reading)^2 (the validation loss
// stays the lagged comparison alone).
std::vector<EpochStats> train_lagged(Mlp& net, const LaggedTransient& ts, const Eigen::MatrixXf& X_static,
                                     const Eigen::MatrixXf& Y_static, const Eigen::MatrixXf& Xval_static,
                                     const Eigen::MatrixXf& Yval_static, const TrainOptions& opts,
                                     const ProgressFn& progress = {});

}  // namespace dieselmpc::train

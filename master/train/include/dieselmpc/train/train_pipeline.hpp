// The `train` step end to end: two CSV datasets (steady state, transient) -> Table 1 -> input
// selection -> Mahalanobis outlier removal -> split + sevenfold duplication -> z-score -> SGD ->
// weights file + report. Every default is the paper's (Sec. 2.1); every one can be overridden.
#pragma once

#include <cstddef>
#include <filesystem>
#include <iosfwd>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "dieselmpc/emissionsnn/contract.hpp"
#include "dieselmpc/nnweights/weights_file.hpp"
#include "dieselmpc/emissionsnn/mlp_inference.hpp"
#include "dieselmpc/train/analyser_lag.hpp"
#include "dieselmpc/train/data_prep.hpp"
#include "dieselmpc/train/input_memory.hpp"
#include "dieselmpc/train/mlp_trainer.hpp"
#include "dieselmpc/train/train_report.hpp"
#include "dieselmpc/signals/signals.hpp"

namespace dieselmpc::csv {
struct Table;
}

namespace dieselmpc::train {

struct TrainConfig {
  std::filesystem::path steady_csv;
  std::filesystem::path transient_csv;
  std::filesystem::path out_dir = "train-out";
  std::filesystem::path weights;  // default: out_dir / "emissions_nn.weights"

  // Model-side names (what the weights file and the FMU call them). The paper's Table 1 candidates,
  // named as in DESIGN.md; q_pilot is the pre-injection quantity.
  std::vector<std::string> candidates = {signals::p_rail, signals::soi_main, signals::q_main, signals::q_pilot, signals::M_e, signals::N_e,
                                         signals::p_im,   signals::p_em,     signals::maf,    signals::u_egr,   signals::u_vgt};
  std::vector<std::string> outputs = {signals::NOx, signals::soot};
  // model name -> CSV column, for data whose columns are named differently.
  std::vector<std::pair<std::string, std::string>> column_map;
  std::vector<std::string> forced_inputs;  // non-empty: use these, skip the selection rule
  // Without forced_inputs, which inputs the network takes (docs/emissionsnn.md, "Input contract"):
  //  - Contract (default): `contract_inputs`, the EmissionsNN FMU's declared inputs, whatever the selection
  //    rule keeps (its verdict is reported beside them), so the weights are ones the FMU loads;
  //  - Selection: the rule's set (a network for another FMU; the EmissionsNN FMU refuses a different set).
  enum class InputSet { Contract, Selection };
  InputSet input_set = InputSet::Contract;
  std::vector<std::string> contract_inputs = nn::emissions_nn_input_names();

  double xcov_threshold = 0.05;
  std::optional<double> epsilon;           // Mahalanobis threshold; unset: sqrt(chi2 quantile); 0: off
  double outlier_quantile = 0.999;
  std::size_t ss_repeat = 7;
  double f_train = 0.70, f_val = 0.15;     // test = the rest
  // How the transient rows are split (the steady-state points are always split at random, as unique points):
  //  - Blocks (`--transient-split blocks`, issue 12): contiguous blocks of `split_block_s` inside each segment
  //    (split_blocks()), training rows within `split_guard_s` of a held-out row left out, so the transient test
  //    figure is a held-out one, not an interpolation between fitted 10 Hz neighbours;
  //  - Random (the default while the shipped network is one trained so; sessions 1-9): a random permutation of
  //    the rows. The default is what reproduces the shipped weights from the command their header records.
  enum class TransientSplit { Blocks, Random };
  TransientSplit transient_split = TransientSplit::Random;
  double split_block_s = 20.0;
  double split_guard_s = 2.5;  // the NOx analyser filter's span at 10 Hz (25 taps, docs/emissionsnn.md)
  std::vector<std::size_t> hidden = {1024, 512, 32};
  Activation output_activation = Activation::Linear;
  TrainOptions opts;
  // Train against the analysers' dynamics (`--analyser-lag`, docs/emissionsnn.md): the transient rows' loss
  // compares each reading with the network's prediction through that analyser's lag (constants from the
  // transient file's header), so the network learns the engine-out value. Minibatches of `lag_block_rows`
  // consecutive transient rows.
  bool analyser_lag = false;
  std::size_t lag_block_rows = 64;
  double lag_static_weight = 0.0;  // `--lag-static-weight`: LaggedTransient::static_weight
  // `--input-lags` (input_memory.hpp): the network also takes each input through a first-order lag of each of these
  // time constants [s]; empty: the paper's static network of the inputs.
  std::vector<double> input_lags_s;
  std::string command_line;                // recorded as provenance
  bool verbose = true;                     // per-epoch progress on the log stream
};

struct TrainResult {
  XcovTable xcov;
  Selection selection;
  std::vector<std::string> inputs;  // the selected inputs, in weights order
  std::string inputs_basis;         // why these: "--inputs", the rule, or the FMU contract (and the rule's verdict)
  double epsilon = 0.0;
  std::size_t ts_rows = 0, ts_removed = 0, ss_rows = 0;
  SplitSizes ts_split, ss_split;
  std::string ts_split_text;        // how the transient rows were split (report and provenance)
  std::size_t train_rows = 0;       // after duplication
  std::vector<EpochStats> history;
  std::vector<MetricsRow> metrics;  // test split, physical units, from the written weights file
  std::filesystem::path weights, report_md, metrics_csv, history_csv, predictions_csv, xcov_csv, plot_svg;
};

// The data side of run_training (read, Table 1, selection, outlier removal, split, duplication), without
// training: what a check of a shipped weights file needs to evaluate it on the same test split.
struct PreparedData {
  TrainResult res;                     // filled up to train_rows (no history, no metrics, no files)
  std::vector<std::string> unit;       // unit of each candidate, then each output, then each memory input
  std::vector<std::size_t> in_idx;     // selected inputs as indices into the candidates, outputs, memory inputs
  Eigen::MatrixXd Xtr, Ytr, Xva, Yva, Xte, Yte;  // dims x samples, physical units; test: transient first
  std::size_t n_test_transient = 0;    // the first n_test_transient test columns are transient
  std::vector<std::size_t> test_rows_transient, test_rows_steady;  // the test columns' rows in the files
  std::vector<std::size_t> train_rows_transient, val_rows_transient;
  std::vector<std::size_t> train_rows_steady;  // unique (the Xtr columns after the transient ones repeat them)
  Eigen::MatrixXd Xts_all, Yts_all;    // every transient row in file order (dims x rows, physical units)
  Segments ts_segments;                // the transient file's runs (each starts in steady state)
  // With cfg.analyser_lag: per output, the analyser and its filter (empty otherwise).
  std::vector<AnalyserLag> lags;
  std::vector<LagFilter> filters;
  // With cfg.input_lags_s: the memory inputs, the last of res.inputs (their columns follow the outputs in `unit`).
  std::vector<LaggedInput> memory;
  // How many of res.inputs are measured (the first ones; the memory inputs follow them).
  std::size_t n_measured_inputs() const { return res.inputs.size() - memory.size(); }
};
PreparedData prepare_data(const TrainConfig& cfg, std::ostream& log);

// The prediction each test column's measured value is compared with (outputs x test columns, physical units):
// the network's output for the steady-state means; for the transient rows, the reading's prediction, i.e.
// with d.filters the network's engine-out predictions of the whole transient sequence through the analysers'
// lag, without them the network's output itself.
Eigen::MatrixXd reading_predictions(const PreparedData& d, nn::MlpInference& inf);
// The network's output for every column of X (inputs x columns, physical units): outputs x columns.
Eigen::MatrixXd predict_columns(const Eigen::MatrixXd& X, nn::MlpInference& inf);
// The network's own output (the engine-out value) for every test column: what the noise-free truth is compared with.
Eigen::MatrixXd engine_predictions(const PreparedData& d, nn::MlpInference& inf);
// A weights file's input normalisation, per input in its order: the name, and the mean and std it z-scores by.
struct InputNormalisation {
  std::vector<std::string> names;
  std::vector<double> mean, sd;
};
InputNormalisation input_normalisation(const nn::NetworkWeights& w);
// Whether a weights file was trained against the analysers' lag (its `analyser_lag` provenance line).
bool trained_with_analyser_lag(const nn::NetworkWeights& w);
// Sets cfg's transient split to the one a weights file records (its `split` provenance line: blocks with their
// length and guard; files that name none were split at random rows), so its test split can be re-derived.
void use_recorded_split(const nn::NetworkWeights& w, TrainConfig& cfg);
// Sets cfg.epsilon to the outlier removal's threshold a weights file records (its `outliers` provenance line,
// "mahalanobis epsilon 0 removed 0": off), so the evaluation re-derives the training rows it was trained on; a file
// without the line leaves cfg unchanged. The value is recorded to 6 digits, which the split check then confirms.
void use_recorded_outlier_removal(const nn::NetworkWeights& w, TrainConfig& cfg);

// The CSV column of a model name: its --map column (cfg.column_map), or the name itself. One rule for the datasets
// and for their truth files (`dyno --truth` writes those with the dataset's own column names).
std::string column_name(const TrainConfig& cfg, const std::string& name);
// Throws std::runtime_error naming the file, the column and the data row (1-based) of the first non-finite value of
// column `column` of `t` (which must have it).
void require_finite(const csv::Table& t, const std::string& column);
// The values of model name `name` in a dataset or truth file `t`, through column_name(), all finite: throws naming the
// file and the missing column, or require_finite()'s row.
const std::vector<double>& dataset_column(const csv::Table& t, const std::string& name, const TrainConfig& cfg);

// Throws std::runtime_error (or csv::CsvError / nn::WeightsError) naming the file, column or row.
TrainResult run_training(const TrainConfig& cfg, std::ostream& log);

}  // namespace dieselmpc::train

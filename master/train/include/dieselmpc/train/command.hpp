// `dieselmpc train`: the paper's NN training procedure (train_pipeline.hpp) on the test-cell CSVs, or
// (--evaluate, --coverage-of) the evaluation of a trained model: test error against the noise-free truth
// and closed-loop coverage, written into the report.
#pragma once

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "dieselmpc/train/coverage.hpp"
#include "dieselmpc/train/train_pipeline.hpp"

namespace dieselmpc::train {

struct TrainCommandOptions {
  TrainCommandOptions();        // the command's defaults (Adam, docs/emissionsnn.md "Optimiser")
  TrainConfig config;           // data, network, optimiser, output, command line
  bool evaluate = false;        // evaluation of config.weights instead of training
  // --transient-split given: an evaluation re-derives the transient split the command line asks for (with its
  // --split-block, --split-guard) instead of the weights' recorded one, e.g. to screen a candidate data set for the
  // retrain it is meant for with an existing network's normalisation.
  bool transient_split_from_command_line = false;
  // --epsilon or --outlier-quantile given: an evaluation removes outliers as the command line asks instead of by
  // the epsilon the weights record (the same screen use).
  bool outlier_removal_from_command_line = false;
  std::filesystem::path truth_steady, truth_transient;  // empty: <dataset>_truth.csv
  std::filesystem::path coverage_of;                    // run files' folder (implies evaluate)
  bool static_floor = false;  // the evaluation also writes the static-map floor (static_floor.hpp; 10-60 s more)
  std::string coverage_component = "nn";
  double coverage_radius_z = kCoverageRadiusZ;          // coverage.hpp
  std::vector<std::pair<std::string, std::string>> coverage_map;  // input -> run-file column
};

// The paper's optimiser and schedule (SGD lr 1e-4 momentum 0.9, StepLR 100 x0.5, 1000 epochs; `--paper-optimizer`).
void paper_optimizer(TrainOptions& options);

// Exit status 0, or 1 on a failure while running (message on stderr); refused options are thrown as UsageError.
int run(const TrainCommandOptions& options);

// The option values' grammar; a mistake is a UsageError naming the option and the value.
std::vector<std::string> parse_list(const std::string& text);  // "a,b,c", no empty item
template <class T>
T parse_number(const std::string& option, const std::string& text);  // double, float, std::size_t (= std::uint64_t)
// "A=B,C=D" (each side non-empty); `what` names the form in messages ("NAME=COLUMN").
std::vector<std::pair<std::string, std::string>> parse_pairs(const std::string& option, const std::string& text,
                                                             const std::string& what);

}  // namespace dieselmpc::train

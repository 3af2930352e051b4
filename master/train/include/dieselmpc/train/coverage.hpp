// Closed-loop coverage of the training data (issue 12): the share of the samples of closed-loop runs whose
// network inputs lie inside the data the network was trained on, by the criterion
//
//   covered  <=>  nearest-neighbour distance to the training rows, in the network's z-scored input space,
//                 at most the 99th percentile of the training rows' own leave-one-out nearest-neighbour
//                 distance (the spacing the training data itself has).
//
// The training rows are those of prepare_data() (the same seed and split), each unique row once (the
// steady-state repeats left out, they would make the training set's own distances zero); z-scored with the
// weights file's mean and std.
#pragma once

#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Dense>

namespace dieselmpc::train {

// Distances from every column of `queries` (d x m) to the nearest column of `reference` (d x n); with
// `leave_one_out`, queries must be the reference itself and a column's own distance is skipped.
std::vector<double> nearest_neighbour_distances(const Eigen::MatrixXd& reference, const Eigen::MatrixXd& queries,
                                                bool leave_one_out);

struct CoverageRun {
  std::string name;        // file name
  std::size_t samples = 0, covered = 0;
  std::vector<std::size_t> outside_range;  // per input: samples outside the training [min, max]
};

struct CoverageReport {
  std::vector<std::string> inputs;
  std::size_t reference_rows = 0;
  double percentile = 99.0;
  double threshold = 0.0;   // z-space distance
  std::vector<CoverageRun> runs;
  std::size_t samples() const;
  std::size_t covered() const;
  double share() const;     // covered / samples
};

// Every *.csv in `runs_dir` (sorted by name), reading input k from column `columns[k]` (e.g. "plant.p_rail",
// the plant output that feeds the network in the closed loop).
// `reference` d x n (physical units), `mean`/`std` the z-score per input, `range_min`/`range_max` the
// training range. Throws std::runtime_error naming the file and the missing column.
CoverageReport closed_loop_coverage(const std::vector<std::string>& inputs, const Eigen::MatrixXd& reference,
                                    const std::vector<double>& mean, const std::vector<double>& std,
                                    const std::filesystem::path& runs_dir, const std::vector<std::string>& columns,
                                    double percentile = 99.0);

// Markdown section ("## Closed-loop coverage ...") for the training report.
std::string coverage_markdown(const CoverageReport& r, const std::string& runs_label);

}  // namespace dieselmpc::train

// Closed-loop coverage of the training data (issue 12): the share of the samples of closed-loop runs whose
// network inputs lie inside the data the network was trained on, by the criterion
//
//   covered  <=>  nearest-neighbour distance to the training rows, in the network's z-scored input space,
//                 at most a fixed radius (kCoverageRadiusZ, `train --coverage-radius`).
//
// The radius is a property of the network's error, not of the data's spacing: it is the distance from the
// nearest training row up to which the held-out test rows' error stays within issue 12's bound (2x the
// raw-sample noise floor), measured by error_by_distance() and reported beside the coverage
// (docs/emissionsnn.md, "Closed-loop coverage"). A threshold taken from the data's own spacing (session 5:
// the 99th percentile of the training rows' leave-one-out distance) falls as the data gets denser, so a
// longer program scored lower; a fixed radius does not, and more data can only cover more.
//
// The training rows are those of prepare_data() (the same seed and split), each unique row once (the
// steady-state repeats left out); z-scored with the weights file's mean and std.
#pragma once

#include <array>
#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Dense>

namespace dieselmpc::train {

// The k nearest columns of `reference` (d x n) to every column of `queries` (d x m), nearest first: one GEMM per
// block of queries (256, fewer for a large reference: the block's distances stay within 64 MB) (|q - r|^2 = |q|^2 + |r|^2 - 2 q.r). `skip[j]` (when given, one per query; -1 = none) is a
// reference column query j must not count as its neighbour (itself, for a leave-one-out estimate). A query with
// fewer than k candidates gets index -1 and distance +inf in the missing places; a non-finite value is never a
// candidate (a query with one has none; a reference column with one is nobody's neighbour).
struct Neighbours {
  std::size_t k = 0;
  std::vector<Eigen::Index> index;  // index[j * k + m]: the m-th nearest reference column of query j
  std::vector<double> distance;     // the same places: Euclidean distances
};
Neighbours nearest_neighbours(const Eigen::MatrixXd& reference, const Eigen::MatrixXd& queries, std::size_t k,
                              const std::vector<Eigen::Index>& skip = {});

// Distances from every column of `queries` (d x m) to the nearest column of `reference` (d x n); with
// `leave_one_out`, queries must be the reference itself and a column's own distance is skipped.
std::vector<double> nearest_neighbour_distances(const Eigen::MatrixXd& reference, const Eigen::MatrixXd& queries,
                                                bool leave_one_out);

struct CoverageRun {
  std::string name;        // file name
  std::size_t samples = 0, covered = 0;
  std::vector<std::size_t> outside_range;  // per input: samples outside the training [min, max]
};

// The default radius in z-space (docs/emissionsnn.md, "Closed-loop coverage": the shipped network's test rows
// within this distance of a training row score at most 2x the raw-sample noise floor).
inline constexpr double kCoverageRadiusZ = 0.5;

struct CoverageReport {
  std::vector<std::string> inputs;
  std::size_t reference_rows = 0;
  double radius = kCoverageRadiusZ;   // z-space distance
  double training_spacing_p99 = 0.0;  // 99th percentile of the training rows' own leave-one-out distance (context)
  std::array<double, 3> sample_distance_quantiles{};  // closed-loop samples' distance: 50th, 90th, 99th percentile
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
                                    double radius_z = kCoverageRadiusZ);

// Markdown section ("## Closed-loop coverage ...") for the training report.
std::string coverage_markdown(const CoverageReport& r, const std::string& runs_label);

// The noise the test cell injected into one output's raw samples, sd = abs + rel * |reading|, read from the
// dataset's header line "# sensor NOx [ppm]: ... noise sd 3 ppm + 1 % of reading" (dieselmpc dyno). Empty when
// the file has no such line.
struct InjectedNoise {
  double abs = 0, rel = 0;  // rel as a fraction
};
std::optional<InjectedNoise> injected_noise(const std::filesystem::path& dataset, const std::string& output);

// The test rows' error as a function of their distance to the nearest training row (z-space), in bins: what
// the coverage radius rests on. Per bin and subset (0 transient, 1 steady state): rows, and per output the
// MAE and the raw-sample noise floor sqrt(2/pi) * mean(abs + rel |measured|) (NaN without a noise figure).
struct DistanceBin {
  double lo = 0, hi = 0;
  std::array<std::size_t, 2> n{};
  std::array<std::vector<double>, 2> mae, floor;  // [subset][output]
};
// `distance[j]`, `measured(o, j)`, `predicted(o, j)` for test column j; columns [0, n_transient) are transient.
std::vector<DistanceBin> error_by_distance(const std::vector<double>& distance, const Eigen::MatrixXd& measured,
                                           const Eigen::MatrixXd& predicted, std::size_t n_transient,
                                           const std::vector<std::optional<InjectedNoise>>& noise,
                                           const std::vector<double>& edges);
std::string error_by_distance_markdown(const std::vector<DistanceBin>& bins, const std::vector<std::string>& outputs,
                                       const std::vector<std::string>& units, double radius_z);
// One cell of those tables: the MAE (3 digits) and, with a floor, " (1.23x)"; "-" without a finite MAE.
std::string mae_cell(double mae, double floor);
// The table of that section alone (rows per bin; MAE and, in brackets, its multiple of the floor).
std::string distance_bins_table(const std::vector<DistanceBin>& bins, const std::vector<std::string>& outputs,
                                const std::vector<std::string>& units);

}  // namespace dieselmpc::train

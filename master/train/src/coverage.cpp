#include "dieselmpc/train/coverage.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/text/number.hpp"
#include "dieselmpc/train/train_pipeline.hpp"

namespace dieselmpc::train {
namespace {

// Linear interpolation between order statistics of sorted `v` (the percentile p in [0, 100]).
double percentile_of_sorted(const std::vector<double>& v, double p) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  const double pos = p / 100.0 * static_cast<double>(v.size() - 1);
  const std::size_t i0 = static_cast<std::size_t>(pos);
  const double f = pos - static_cast<double>(i0);
  return i0 + 1 < v.size() ? v[i0] * (1 - f) + v[i0 + 1] * f : v.back();
}

}  // namespace

Neighbours nearest_neighbours(const Eigen::MatrixXd& R, const Eigen::MatrixXd& Q, std::size_t k,
                              const std::vector<Eigen::Index>& skip) {
  if (R.rows() != Q.rows()) throw std::invalid_argument("nearest_neighbours: dimension mismatch");
  if (R.cols() == 0) throw std::invalid_argument("nearest_neighbours: no reference rows");
  if (k == 0) throw std::invalid_argument("nearest_neighbours: k must be at least 1");
  if (!skip.empty() && skip.size() != static_cast<std::size_t>(Q.cols()))
    throw std::invalid_argument("nearest_neighbours: one skip entry per query needed");
  const Eigen::VectorXd rn = R.colwise().squaredNorm().transpose();
  const std::size_t m = static_cast<std::size_t>(Q.cols());
  Neighbours out;
  out.k = k;
  out.index.assign(m * k, -1);
  out.distance.assign(m * k, std::numeric_limits<double>::infinity());
  // Queries per block: at most 256, and a distance block D (reference x block) of at most 2^23 doubles (64 MB).
  const Eigen::Index kBlock = std::clamp<Eigen::Index>((Eigen::Index{1} << 23) / R.cols(), 1, 256);
  Eigen::MatrixXd D;
  for (Eigen::Index b0 = 0; b0 < Q.cols(); b0 += kBlock) {
    const Eigen::Index nb = std::min(kBlock, Q.cols() - b0);
    // Squared distances, reference x query: each query's candidates are one contiguous column.
    D.noalias() = -2.0 * (R.transpose() * Q.middleCols(b0, nb));
    D.colwise() += rn;
    D.rowwise() += Q.middleCols(b0, nb).colwise().squaredNorm();
    for (Eigen::Index i = 0; i < nb; ++i) {
      const std::size_t j = static_cast<std::size_t>(b0 + i);
      const Eigen::Index own = skip.empty() ? -1 : skip[j];
      Eigen::Index* idx = &out.index[j * k];
      double* dist = &out.distance[j * k];  // squared until the end, kept sorted (insertion: k is small)
      for (Eigen::Index r = 0; r < R.cols(); ++r) {
        // Compared before clamping: a NaN (a NaN in the query or in this reference column) never qualifies, where
        // max(0, NaN) = 0 would make it the nearest; the clamp only removes the expansion's rounding below 0.
        if (!(D(r, i) < dist[k - 1]) || r == own) continue;
        const double v = std::max(0.0, D(r, i));
        std::size_t at = k - 1;
        for (; at > 0 && dist[at - 1] > v; --at) {
          dist[at] = dist[at - 1];
          idx[at] = idx[at - 1];
        }
        dist[at] = v;
        idx[at] = r;
      }
      for (std::size_t q = 0; q < k; ++q) dist[q] = std::sqrt(dist[q]);
    }
  }
  return out;
}

std::vector<double> nearest_neighbour_distances(const Eigen::MatrixXd& R, const Eigen::MatrixXd& Q, bool loo) {
  std::vector<Eigen::Index> self;
  if (loo) {
    if (R.cols() != Q.cols()) throw std::invalid_argument("nearest_neighbour_distances: leave-one-out needs queries = reference");
    for (Eigen::Index j = 0; j < Q.cols(); ++j) self.push_back(j);
  }
  return nearest_neighbours(R, Q, 1, self).distance;
}

std::size_t CoverageReport::samples() const {
  std::size_t n = 0;
  for (const auto& r : runs) n += r.samples;
  return n;
}
std::size_t CoverageReport::covered() const {
  std::size_t n = 0;
  for (const auto& r : runs) n += r.covered;
  return n;
}
double CoverageReport::share() const { return samples() ? static_cast<double>(covered()) / static_cast<double>(samples()) : 0.0; }

CoverageReport closed_loop_coverage(const std::vector<std::string>& inputs, const Eigen::MatrixXd& reference,
                                    const std::vector<double>& mean, const std::vector<double>& sd,
                                    const std::filesystem::path& runs_dir, const std::vector<std::string>& columns,
                                    double radius_z) {
  const std::size_t d = inputs.size();
  if (static_cast<std::size_t>(reference.rows()) != d || mean.size() != d || sd.size() != d || columns.size() != d)
    throw std::invalid_argument("closed_loop_coverage: inputs, reference rows and statistics differ in size");
  if (!(radius_z > 0) || !std::isfinite(radius_z))
    throw std::invalid_argument("closed_loop_coverage: the radius must be a positive finite z-space distance");
  CoverageReport rep;
  rep.inputs = inputs;
  rep.radius = radius_z;
  rep.reference_rows = static_cast<std::size_t>(reference.cols());
  Eigen::VectorXd m(d), s(d), lo(d), hi(d);
  for (std::size_t k = 0; k < d; ++k) {
    m[k] = mean[k];
    s[k] = sd[k];
    lo[k] = reference.row(k).minCoeff();
    hi[k] = reference.row(k).maxCoeff();
  }
  const Eigen::MatrixXd Rz = (reference.colwise() - m).array().colwise() / s.array();
  if (Rz.cols() > 1) {
    std::vector<double> own = nearest_neighbour_distances(Rz, Rz, true);
    std::sort(own.begin(), own.end());
    rep.training_spacing_p99 = percentile_of_sorted(own, 99.0);
  }
  std::vector<double> all_distances;

  std::vector<std::filesystem::path> files;
  if (!std::filesystem::is_directory(runs_dir)) throw std::runtime_error(runs_dir.string() + ": not a folder of run CSVs");
  for (const auto& e : std::filesystem::directory_iterator(runs_dir))
    if (e.is_regular_file() && e.path().extension() == ".csv") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  if (files.empty()) throw std::runtime_error(runs_dir.string() + ": no *.csv run files");
  for (const auto& file : files) {
    const csv::Table t = csv::read_csv(file);
    CoverageRun run;
    run.name = file.filename().string();
    run.outside_range.assign(d, 0);
    std::vector<const std::vector<double>*> cols;
    for (std::size_t k = 0; k < d; ++k) {
      const std::string& c = columns[k];
      if (!t.find(c))
        throw std::runtime_error(file.string() + ": no column '" + c + "' (the network input " + inputs[k] + ")");
      require_finite(t, c);
      cols.push_back(&t.column(c));
    }
    const Eigen::Index n = static_cast<Eigen::Index>(t.rows());
    Eigen::MatrixXd Q(d, n);
    for (std::size_t k = 0; k < d; ++k)
      for (Eigen::Index j = 0; j < n; ++j) {
        const double v = (*cols[k])[static_cast<std::size_t>(j)];
        if (v < lo[k] || v > hi[k]) ++run.outside_range[k];
        Q(k, j) = (v - m[k]) / s[k];
      }
    const std::vector<double> dist = nearest_neighbour_distances(Rz, Q, false);
    run.samples = dist.size();
    for (double x : dist) run.covered += x <= rep.radius ? 1 : 0;
    all_distances.insert(all_distances.end(), dist.begin(), dist.end());
    rep.runs.push_back(std::move(run));
  }
  std::sort(all_distances.begin(), all_distances.end());
  rep.sample_distance_quantiles = {percentile_of_sorted(all_distances, 50), percentile_of_sorted(all_distances, 90),
                                   percentile_of_sorted(all_distances, 99)};
  return rep;
}

std::string coverage_markdown(const CoverageReport& r, const std::string& runs_label) {
  std::ostringstream o;
  o << "## Closed-loop coverage\n\n"
    << "Share of the closed-loop samples of " << runs_label << " whose " << r.inputs.size()
    << " network inputs lie inside the training data: a sample is covered when its nearest-neighbour distance to the "
    << r.reference_rows << " unique training rows, in the network's z-scored space of its measured inputs, is at most "
    << text::general(r.radius)
    << ", a fixed radius (chosen in session 6, where the steady-state test rows within it stayed within 2x the "
       "raw-sample noise floor; this network's own figures by distance: \"Test error by distance to the training "
       "data\"), so denser data can only cover more. Target >= 99 %.\n\n"
    << "**Covered: " << r.covered() << " of " << r.samples() << " samples, " << text::fixed(100.0 * r.share(), 2)
    << " %.** The closed-loop samples' distance to the nearest training row: median " << text::general(r.sample_distance_quantiles[0], 3)
    << ", 90th percentile " << text::general(r.sample_distance_quantiles[1], 3) << ", 99th percentile "
    << text::general(r.sample_distance_quantiles[2], 3) << " (for comparison, the training rows' own leave-one-out spacing, 99th percentile: "
    << text::general(r.training_spacing_p99, 3) << ").\n\n| run | samples | covered [%] |";
  for (const auto& in : r.inputs) o << " " << in << " outside range [%] |";
  o << "\n|---|---:|---:|";
  for (std::size_t k = 0; k < r.inputs.size(); ++k) o << "---:|";
  o << '\n';
  for (const auto& run : r.runs) {
    const double n = static_cast<double>(std::max<std::size_t>(run.samples, 1));
    o << "| " << run.name << " | " << run.samples << " | " << text::fixed(100.0 * static_cast<double>(run.covered) / n, 2) << " |";
    for (std::size_t v : run.outside_range) o << " " << text::fixed(100.0 * static_cast<double>(v) / n, 2) << " |";
    o << '\n';
  }
  return o.str();
}

std::optional<InjectedNoise> injected_noise(const std::filesystem::path& dataset, const std::string& output) {
  std::ifstream in(dataset);
  if (!in) throw std::runtime_error(dataset.string() + ": cannot be read");
  const std::string key = "# sensor " + output + " [";
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] != '#') break;  // the header block ends at the names row
    if (line.rfind(key, 0) != 0) continue;
    const std::size_t at = line.find("noise sd ");
    if (at == std::string::npos) return std::nullopt;
    std::istringstream f(line.substr(at + 9));
    double a = 0, r = 0;
    std::string unit, plus, pct;
    if (!(f >> a >> unit >> plus >> r >> pct) || plus != "+" || pct != "%")
      throw std::runtime_error(dataset.string() + ": cannot read the noise of '" + output + "' from: " + line);
    return InjectedNoise{a, r / 100.0};
  }
  return std::nullopt;
}

std::vector<DistanceBin> error_by_distance(const std::vector<double>& distance, const Eigen::MatrixXd& measured,
                                           const Eigen::MatrixXd& predicted, std::size_t n_transient,
                                           const std::vector<std::optional<InjectedNoise>>& noise,
                                           const std::vector<double>& edges) {
  const std::size_t n_out = static_cast<std::size_t>(measured.rows());
  if (static_cast<std::size_t>(measured.cols()) != distance.size() || predicted.rows() != measured.rows() ||
      predicted.cols() != measured.cols() || noise.size() != n_out || n_transient > distance.size() || edges.size() < 2)
    throw std::invalid_argument("error_by_distance: sizes differ");
  std::vector<DistanceBin> bins(edges.size() - 1);
  std::vector<std::array<std::vector<double>, 2>> sum_abs(bins.size()), sum_sd(bins.size());
  for (std::size_t b = 0; b < bins.size(); ++b) {
    bins[b].lo = edges[b];
    bins[b].hi = edges[b + 1];
    for (int sub = 0; sub < 2; ++sub) {
      sum_abs[b][sub].assign(n_out, 0.0);
      sum_sd[b][sub].assign(n_out, 0.0);
    }
  }
  for (std::size_t j = 0; j < distance.size(); ++j) {
    const auto it = std::upper_bound(edges.begin(), edges.end(), distance[j]);
    if (it == edges.begin() || it == edges.end()) continue;  // outside [edges.front(), edges.back())
    const std::size_t b = static_cast<std::size_t>(it - edges.begin()) - 1;
    const int sub = j < n_transient ? 0 : 1;
    ++bins[b].n[sub];
    for (std::size_t o = 0; o < n_out; ++o) {
      const Eigen::Index oi = static_cast<Eigen::Index>(o), ji = static_cast<Eigen::Index>(j);
      sum_abs[b][sub][o] += std::abs(predicted(oi, ji) - measured(oi, ji));
      if (noise[o]) sum_sd[b][sub][o] += noise[o]->abs + noise[o]->rel * std::abs(measured(oi, ji));
    }
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (std::size_t b = 0; b < bins.size(); ++b)
    for (int sub = 0; sub < 2; ++sub) {
      const double n = static_cast<double>(bins[b].n[sub]);
      bins[b].mae[sub].assign(n_out, nan);
      bins[b].floor[sub].assign(n_out, nan);
      if (n == 0) continue;
      for (std::size_t o = 0; o < n_out; ++o) {
        bins[b].mae[sub][o] = sum_abs[b][sub][o] / n;
        if (noise[o]) bins[b].floor[sub][o] = std::sqrt(2.0 / std::numbers::pi) * sum_sd[b][sub][o] / n;
      }
    }
  return bins;
}

std::string error_by_distance_markdown(const std::vector<DistanceBin>& bins, const std::vector<std::string>& outputs,
                                       const std::vector<std::string>& units, double radius_z) {
  std::ostringstream o;
  o << "## Test error by distance to the training data\n\n"
    << "The test rows (held out of training) binned by their nearest-neighbour distance to the unique training rows "
       "in the network's z-scored space of its measured inputs (its lagged inputs, if any, left out): mean absolute error and, in brackets, its multiple of the raw-sample "
       "noise floor sqrt(2/pi) * mean(sd) of the same rows (sd = the noise the cell injected, from the dataset "
       "headers). The coverage radius (" << text::general(radius_z) << ") is meant to be the distance up to which these "
       "stay within issue 12's 2x; the criterion itself does not depend on how dense the data are.\n\n"
    << distance_bins_table(bins, outputs, units);
  return o.str();
}

std::string mae_cell(double mae, double floor) {
  if (!std::isfinite(mae)) return "-";
  std::string c = text::general(mae, 3);
  if (std::isfinite(floor) && floor > 0) c += " (" + text::fixed(mae / floor, 2) + "x)";
  return c;
}

std::string distance_bins_table(const std::vector<DistanceBin>& bins, const std::vector<std::string>& outputs,
                                const std::vector<std::string>& units) {
  std::ostringstream o;
  o << "| distance | transient rows | steady-state rows |";
  for (std::size_t k = 0; k < outputs.size(); ++k)
    o << " transient " << outputs[k] << " [" << units[k] << "] | steady-state " << outputs[k] << " [" << units[k] << "] |";
  o << "\n|---|---:|---:|";
  for (std::size_t k = 0; k < outputs.size(); ++k) o << "---:|---:|";
  o << '\n';
  for (const DistanceBin& b : bins) {
    o << "| " << text::general(b.lo) << "-" << (std::isinf(b.hi) ? std::string("inf") : text::general(b.hi)) << " | " << b.n[0]
      << " | " << b.n[1] << " |";
    for (std::size_t k = 0; k < outputs.size(); ++k)
      o << " " << mae_cell(b.mae[0][k], b.floor[0][k]) << " | " << mae_cell(b.mae[1][k], b.floor[1][k]) << " |";
    o << '\n';
  }
  return o.str();
}

}  // namespace dieselmpc::train

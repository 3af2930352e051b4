#include "dieselmpc/train/coverage.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "dieselmpc/csv/csv_table.hpp"

namespace dieselmpc::train {
namespace {

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

}  // namespace

std::vector<double> nearest_neighbour_distances(const Eigen::MatrixXd& R, const Eigen::MatrixXd& Q, bool loo) {
  if (R.rows() != Q.rows()) throw std::invalid_argument("nearest_neighbour_distances: dimension mismatch");
  if (R.cols() == 0) throw std::invalid_argument("nearest_neighbour_distances: no reference rows");
  const Eigen::VectorXd rn = R.colwise().squaredNorm().transpose();
  std::vector<double> out(static_cast<std::size_t>(Q.cols()));
  constexpr Eigen::Index kBlock = 256;
  for (Eigen::Index b0 = 0; b0 < Q.cols(); b0 += kBlock) {
    const Eigen::Index nb = std::min(kBlock, Q.cols() - b0);
    const Eigen::MatrixXd Qb = Q.middleCols(b0, nb);
    // |q - r|^2 = |q|^2 + |r|^2 - 2 q.r, one GEMM per block.
    Eigen::MatrixXd D = -2.0 * (Qb.transpose() * R);
    D.colwise() += Qb.colwise().squaredNorm().transpose();
    D.rowwise() += rn.transpose();
    for (Eigen::Index i = 0; i < nb; ++i) {
      if (loo) D(i, b0 + i) = std::numeric_limits<double>::infinity();
      out[static_cast<std::size_t>(b0 + i)] = std::sqrt(std::max(0.0, D.row(i).minCoeff()));
    }
  }
  return out;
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
                                    double percentile) {
  const std::size_t d = inputs.size();
  if (static_cast<std::size_t>(reference.rows()) != d || mean.size() != d || sd.size() != d || columns.size() != d)
    throw std::invalid_argument("closed_loop_coverage: inputs, reference rows and statistics differ in size");
  CoverageReport rep;
  rep.inputs = inputs;
  rep.percentile = percentile;
  rep.reference_rows = static_cast<std::size_t>(reference.cols());
  Eigen::VectorXd m(d), s(d), lo(d), hi(d);
  for (std::size_t k = 0; k < d; ++k) {
    m[k] = mean[k];
    s[k] = sd[k];
    lo[k] = reference.row(k).minCoeff();
    hi[k] = reference.row(k).maxCoeff();
  }
  const Eigen::MatrixXd Rz = (reference.colwise() - m).array().colwise() / s.array();
  std::vector<double> own = nearest_neighbour_distances(Rz, Rz, true);
  std::sort(own.begin(), own.end());
  const double pos = percentile / 100.0 * static_cast<double>(own.size() - 1);
  const std::size_t i0 = static_cast<std::size_t>(pos);
  const double f = pos - static_cast<double>(i0);
  rep.threshold = i0 + 1 < own.size() ? own[i0] * (1 - f) + own[i0 + 1] * f : own.back();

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
    for (double x : dist) run.covered += x <= rep.threshold ? 1 : 0;
    rep.runs.push_back(std::move(run));
  }
  return rep;
}

std::string coverage_markdown(const CoverageReport& r, const std::string& runs_label) {
  std::ostringstream o;
  o << "## Closed-loop coverage\n\n"
    << "Share of the closed-loop samples of " << runs_label << " whose " << r.inputs.size()
    << " network inputs lie inside the training data: a sample is covered when its nearest-neighbour distance to the "
    << r.reference_rows << " unique training rows, in the network's z-scored input space, is at most the "
    << fmt("%g", r.percentile) << "th percentile of the training rows' own leave-one-out nearest-neighbour distance ("
    << fmt("%.4g", r.threshold) << "). Target >= 99 %.\n\n"
    << "**Covered: " << r.covered() << " of " << r.samples() << " samples, " << fmt("%.2f", 100.0 * r.share())
    << " %.**\n\n| run | samples | covered [%] |";
  for (const auto& in : r.inputs) o << " " << in << " outside range [%] |";
  o << "\n|---|---:|---:|";
  for (std::size_t k = 0; k < r.inputs.size(); ++k) o << "---:|";
  o << '\n';
  for (const auto& run : r.runs) {
    const double n = static_cast<double>(std::max<std::size_t>(run.samples, 1));
    o << "| " << run.name << " | " << run.samples << " | " << fmt("%.2f", 100.0 * static_cast<double>(run.covered) / n) << " |";
    for (std::size_t v : run.outside_range) o << " " << fmt("%.2f", 100.0 * static_cast<double>(v) / n) << " |";
    o << '\n';
  }
  return o.str();
}

}  // namespace dieselmpc::train

// The static-map floor (train/static_floor.hpp): the k-nearest-neighbour search against a brute-force loop; on a
// synthetic test cell whose truth IS a static function of the inputs the floor falls to the noise floor, and on
// one whose truth depends on a lagged state the inputs do not carry it stays well above it (and falls once the
// state is an input); and `train --evaluate` writes the section, or says why not.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numbers>
#include <numeric>
#include <sstream>
#include <string>
#include <vector>

#include "dieselmpc/test_support/command.hpp"
#include "dieselmpc/test_support/scratch.hpp"
#include "dieselmpc/train/rng.hpp"
#include "dieselmpc/train/static_floor.hpp"

namespace tr = dieselmpc::train;
namespace fs = std::filesystem;
using dieselmpc::test_support::read_text;

namespace {

TEST(StaticFloor, KNearestNeighboursEqualABruteForceSortAndSkipTheirOwnRow) {
  Eigen::MatrixXd R = Eigen::MatrixXd::Random(4, 600), Q = Eigen::MatrixXd::Random(4, 300);
  Q.col(7) = R.col(11);  // a query on a reference row, which it must skip
  std::vector<Eigen::Index> skip(300, -1);
  skip[7] = 11;
  const std::size_t k = 5;
  const tr::Neighbours nb = tr::nearest_neighbours(R, Q, k, skip);
  for (Eigen::Index j = 0; j < Q.cols(); ++j) {
    std::vector<std::pair<double, Eigen::Index>> all;
    for (Eigen::Index i = 0; i < R.cols(); ++i)
      if (i != skip[static_cast<std::size_t>(j)]) all.push_back({(R.col(i) - Q.col(j)).norm(), i});
    std::sort(all.begin(), all.end());
    for (std::size_t m = 0; m < k; ++m) {
      EXPECT_EQ(nb.index[static_cast<std::size_t>(j) * k + m], all[m].second) << j << " " << m;
      EXPECT_NEAR(nb.distance[static_cast<std::size_t>(j) * k + m], all[m].first, 1e-7) << j << " " << m;
    }
  }
  EXPECT_GT(nb.distance[7 * k], 0.0) << "the query's own row is skipped";
  // Fewer candidates than k: the rest are marked.
  const tr::Neighbours few = tr::nearest_neighbours(R.leftCols(2), Q.leftCols(1), 3);
  EXPECT_EQ(few.index[2], -1);
  EXPECT_TRUE(std::isinf(few.distance[2]));
  EXPECT_THROW(tr::nearest_neighbours(R, Q, 0), std::invalid_argument);
  EXPECT_THROW(tr::nearest_neighbours(R, Q.topRows(3), 1), std::invalid_argument);
}

TEST(StaticFloor, ANonFiniteValueIsNeverANeighbour) {
  Eigen::MatrixXd R = Eigen::MatrixXd::Random(3, 50), Q = Eigen::MatrixXd::Random(3, 20);
  R(1, 5) = std::numeric_limits<double>::quiet_NaN();  // a reference column with a NaN: nobody's neighbour
  Q(2, 4) = std::numeric_limits<double>::quiet_NaN();  // a query with a NaN: no neighbour at all
  const std::size_t k = 3;
  const tr::Neighbours nb = tr::nearest_neighbours(R, Q, k);
  for (std::size_t j = 0; j < 20; ++j)
    for (std::size_t m = 0; m < k; ++m) {
      EXPECT_NE(nb.index[j * k + m], 5) << "query " << j;
      if (j == 4) {
        EXPECT_EQ(nb.index[j * k + m], -1);
        EXPECT_TRUE(std::isinf(nb.distance[j * k + m]));
      } else {
        EXPECT_GE(nb.index[j * k + m], 0) << "query " << j;
        EXPECT_TRUE(std::isfinite(nb.distance[j * k + m])) << "query " << j;
      }
    }
}

// A synthetic test cell at 10 Hz: x1 held at a random level for 0.5-3 s, then stepped; x2 drifting slowly; a state s
// that follows x1 through a first-order lag of 2 s (as the intake EGR fraction follows the valve). The engine-out
// truth is f(x1, x2) + c (s - x1); the reading is the truth through a CLD-like analyser lag plus noise of sd 0.05.
// Steady-state points: s = x1, readings the truth plus the noise of a 300-sample mean. The transient rows are split
// in blocks of 200 rows (one in seven tested, one in seven validated, a guard of 25 rows), as `--transient-split blocks`.
struct Cell {
  tr::StaticFloorData d;
  Eigen::MatrixXd ts_x, ss_x, ts_xs, ss_xs;  // inputs (x1, x2), and (x1, x2, s)
};

double f_static(double x1, double x2) { return std::sin(2.0 * x1) + 0.5 * x2 * x2 + 0.3 * x1 * x2; }

Cell make_cell(double c_hidden) {
  constexpr std::size_t n = 24000, n_ss = 400;
  constexpr double h = 0.1, tau_s = 2.0, noise_sd = 0.05;
  tr::Rng rng(7, tr::RngStream::Synthetic);
  Cell cell;
  tr::StaticFloorData& d = cell.d;
  cell.ts_x.resize(2, n);
  cell.ts_xs.resize(3, n);
  Eigen::MatrixXd truth(1, n);
  double x1 = 0, s = 0, hold = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (hold <= 0) {
      x1 = 2 * rng.uniform01() - 1;
      hold = 0.5 + 2.5 * rng.uniform01();
    }
    hold -= h;
    s += (x1 - s) * (1 - std::exp(-h / tau_s));
    const double x2 = std::sin(2 * std::numbers::pi * static_cast<double>(i) * h / 97.0) * std::cos(2 * std::numbers::pi * static_cast<double>(i) * h / 41.0);
    const Eigen::Index c = static_cast<Eigen::Index>(i);
    cell.ts_x.col(c) << x1, x2;
    cell.ts_xs.col(c) << x1, x2, s;
    truth(0, c) = f_static(x1, x2) + c_hidden * (s - x1);
  }
  d.ts_target = truth;
  d.segments.first.assign(n, 0);
  d.segments.last.assign(n, n - 1);
  d.filters = {tr::lag_filter(tr::AnalyserLag{0.2, 0.35, 0.5}, h)};
  d.ts_reading = tr::apply_lag(truth, d.filters, d.segments);
  for (Eigen::Index i = 0; i < d.ts_reading.cols(); ++i) d.ts_reading(0, i) += noise_sd * rng.normal();
  d.noise = {tr::InjectedNoise{noise_sd, 0.0}};
  for (std::size_t b = 0; b * 200 < n; ++b)
    for (std::size_t i = b * 200; i < std::min(n, (b + 1) * 200); ++i) {
      const auto held = [](std::size_t blk) { return blk % 7 == 3 || blk % 7 == 5; };
      if (b % 7 == 3) d.ts_test.push_back(i);
      else if (b % 7 == 5) continue;
      else if ((held(b + 1) && i + 25 >= (b + 1) * 200) || (b > 0 && held(b - 1) && i < b * 200 + 25)) continue;  // the guard
      else d.ts_train.push_back(i);
    }
  cell.ss_x.resize(2, n_ss);
  cell.ss_xs.resize(3, n_ss);
  d.ss_target.resize(1, n_ss);
  d.ss_reading.resize(1, n_ss);
  for (std::size_t i = 0; i < n_ss; ++i) {
    const double a = 2 * rng.uniform01() - 1, b = 2 * rng.uniform01() - 1;
    const Eigen::Index c = static_cast<Eigen::Index>(i);
    cell.ss_x.col(c) << a, b;
    cell.ss_xs.col(c) << a, b, a;
    d.ss_target(0, c) = f_static(a, b);
    d.ss_reading(0, c) = d.ss_target(0, c) + noise_sd / std::sqrt(300.0) * rng.normal();
    (i % 10 < 7 ? d.ss_train : d.ss_test).push_back(i);
  }
  return cell;
}

const std::vector<tr::StaticEstimator> kKs{{1, false}, {2, false}, {4, false}, {8, false}, {16, false}, {16, true}};

TEST(StaticFloor, AStaticTruthIsEstimatedDownToTheNoiseFloorOnHeldOutBlocks) {
  const Cell cell = make_cell(0.0);
  const tr::StaticFloor f = tr::static_floor(cell.d, tr::static_floor_neighbours(cell.d, cell.ts_x, cell.ss_x, 16), kKs);
  const tr::StaticFloorFigures& best = f.by_k[f.best];
  EXPECT_GT(best.reading.n[0], 3000u);
  EXPECT_LT(best.ratio(0, 0), 1.15) << "transient, " << best.estimator.name();
  EXPECT_GT(best.ratio(0, 0), 0.85) << "the readings' noise is a floor no estimate goes below";
  EXPECT_LT(best.mae_truth[0][0], 0.3 * 0.05) << "against the truth, well below the noise";
  // The steady-state means carry 1/sqrt(300) of the raw noise: judged against the raw floor they score below 1x, and
  // what is left is the estimator's interpolation error over the sparse points (the bias the section reports).
  EXPECT_LT(best.ratio(1, 0), 1.5);
}

TEST(StaticFloor, AHiddenLaggedStateKeepsTheFloorWellAboveTheNoiseUntilItIsAnInput) {
  const Cell cell = make_cell(1.0);
  const tr::StaticFloor without = tr::static_floor(cell.d, tr::static_floor_neighbours(cell.d, cell.ts_x, cell.ss_x, 16), kKs);
  const tr::StaticFloor with = tr::static_floor(cell.d, tr::static_floor_neighbours(cell.d, cell.ts_xs, cell.ss_xs, 16), kKs);
  for (const tr::StaticFloorFigures& fk : without.by_k) EXPECT_GT(fk.ratio(0, 0), 3.0) << "no estimator reaches the floor: " << fk.estimator.name();
  EXPECT_LT(with.by_k[with.best].ratio(0, 0), 1.4) << "the state as an input removes it (measured 1.23x)";
  // The steady-state points (s = x1 there) have transient rows as their nearest neighbours, whose hidden part the
  // inputs do not tell apart: only with the state are they estimated well too.
  EXPECT_LT(with.by_k[with.best].ratio(1, 0), 1.5);
}

TEST(StaticFloor, TheLagWindowUsesTheEstimatesNotTheTruthOfNeighbouringTrainingRows) {
  // With random rows as the split, every test row's lag window is mostly training rows; each leaves itself out, so
  // k = 1 is its nearest OTHER row, never its own truth. Were a window row's own truth its estimate, the readings
  // would be matched by the truth through the lag (the hidden state included) and score near the noise floor
  // (measured 1.19x without the skip, 3.35x with it).
  Cell cell = make_cell(1.0);
  tr::StaticFloorData& d = cell.d;
  d.ts_train.clear();
  d.ts_test.clear();
  for (std::size_t i = 0; i < static_cast<std::size_t>(d.ts_target.cols()); ++i) (i % 7 == 3 ? d.ts_test : d.ts_train).push_back(i);
  const tr::StaticFloorNeighbours nb = tr::static_floor_neighbours(d, cell.ts_x, cell.ss_x, 4);
  EXPECT_EQ(nb.ts_rows.size(), static_cast<std::size_t>(d.ts_target.cols())) << "the windows cover every row";
  std::vector<Eigen::Index> ref_of_row(static_cast<std::size_t>(d.ts_target.cols()), -1);  // reference columns: ts_train first
  for (std::size_t c = 0; c < d.ts_train.size(); ++c) ref_of_row[d.ts_train[c]] = static_cast<Eigen::Index>(c);
  std::size_t own = 0, training_rows = 0;
  for (std::size_t j = 0; j < nb.ts_rows.size(); ++j) {
    EXPECT_NE(nb.ts.index[j * nb.ts.k], -1);
    if (const Eigen::Index c = ref_of_row[nb.ts_rows[j]]; c >= 0) {
      ++training_rows;
      for (std::size_t m = 0; m < nb.ts.k; ++m) own += nb.ts.index[j * nb.ts.k + m] == c ? 1 : 0;
    }
  }
  EXPECT_GT(training_rows, nb.ts_rows.size() / 2);
  EXPECT_EQ(own, 0u) << "training rows of the windows with their own reference column among their neighbours";
  const tr::StaticFloor f = tr::static_floor(d, nb, {{1, false}});
  EXPECT_GT(f.by_k[0].ratio(0, 0), 2.0) << "the hidden state is not read back from the window rows' own truth";
  EXPECT_GT(f.by_k[0].mae_truth[0][0], 1e-3);
  EXPECT_THROW(tr::static_floor(d, nb, {{8, false}}), std::invalid_argument) << "k beyond the neighbours searched";
  EXPECT_THROW(tr::static_floor(d, nb, {{3, true}}), std::invalid_argument) << "a local fit of 3 parameters over 3";
  tr::StaticFloorData shorter = d;
  shorter.ts_target = d.ts_target.leftCols(100);  // readings alike, so only the neighbours' rows are beyond
  shorter.ts_reading = d.ts_reading.leftCols(100);
  EXPECT_THROW(tr::static_floor(shorter, nb, {{1, false}}), std::invalid_argument) << "rows beyond the target";
}

// Files of the hidden-state cell: inputs a, b; outputs NOx (column `nox_column`), soot; chi_egr the hidden state;
// `<name>_truth.csv` beside.
void write_cell(const fs::path& dir, const std::string& nox_column = "NOx") {
  const Cell cell = make_cell(1.0);
  auto write = [&](const fs::path& file, bool steady, bool truth) {
    std::ofstream f(file);
    f << "# sensor NOx [ppm]: test analyser; delay 0 s, lag 0 s, noise sd 0.05 ppm + 0 % of reading\n"
      << "# sensor soot [%]: test analyser; delay 0 s, lag 0 s, noise sd 0.05 % + 0 % of reading\n"
      << "time,a,b," << nox_column << ",soot,chi_egr\ns,1,1,ppm,%,%\n";
    const tr::StaticFloorData& d = cell.d;
    const Eigen::MatrixXd& x = steady ? cell.ss_xs : cell.ts_xs;
    const Eigen::MatrixXd& y = truth ? (steady ? d.ss_target : d.ts_target) : (steady ? d.ss_reading : d.ts_reading);
    for (Eigen::Index i = 0; i < (steady ? x.cols() : 6000); ++i)
      f << 0.1 * static_cast<double>(i) << ',' << x(0, i) << ',' << x(1, i) << ',' << y(0, i) << ',' << 1 + 0.5 * y(0, i) << ','
        << x(2, i) << '\n';
  };
  for (bool truth : {false, true}) {
    write(dir / (truth ? "steady_truth.csv" : "steady.csv"), true, truth);
    write(dir / (truth ? "transient_truth.csv" : "transient.csv"), false, truth);
  }
}

TEST(StaticFloor, EvaluateWritesTheSectionOrSaysWhichTruthFileIsMissing) {
  const dieselmpc::test_support::Scratch scratch("static_floor");
  const fs::path& dir = scratch.path();
  write_cell(dir);
  const std::vector<std::string> common = {"train", "--steady-state", (dir / "steady.csv").string(), "--transient",
                                           (dir / "transient.csv").string(), "--out", (dir / "out").string(),
                                           "--candidates", "a,b", "--inputs", "a,b", "--epsilon", "0", "--hidden=8",
                                           "--epochs", "1", "--quiet", "--transient-split", "blocks"};
  auto with = [&](std::vector<std::string> extra) {
    std::vector<std::string> a = common;
    a.insert(a.end(), extra.begin(), extra.end());
    testing::internal::CaptureStdout();
    testing::internal::CaptureStderr();
    const int rc = dieselmpc::test_support::run_dieselmpc(a);
    (void)testing::internal::GetCapturedStdout();
    return std::make_pair(rc, testing::internal::GetCapturedStderr());
  };
  const auto [rc_alone, err_alone] = with({"--static-floor"});
  EXPECT_EQ(rc_alone, 2) << "a usage error, not a training run";
  EXPECT_NE(err_alone.find("--static-floor needs --evaluate"), std::string::npos) << err_alone;
  EXPECT_FALSE(fs::exists(dir / "out" / "emissions_nn.weights")) << "nothing trained";
  ASSERT_EQ(with({}).first, 0);
  ASSERT_EQ(with({"--evaluate"}).first, 0);
  EXPECT_EQ(read_text(dir / "out" / "report.md").find("## Static-map floor"), std::string::npos) << "only on request";
  ASSERT_EQ(with({"--evaluate", "--static-floor"}).first, 0);
  const std::string report = read_text(dir / "out" / "report.md");
  const std::size_t at = report.find("## Static-map floor");
  ASSERT_NE(at, std::string::npos) << report;
  for (const char* part : {"static map of the measured 2 inputs", "static map of the noise-free 2 inputs",
                           "the truth's chi_egr", "measured inputs + measured chi_egr", "estimator check", "### Against k",
                           "### Against the distance"})
    EXPECT_NE(report.find(part, at), std::string::npos) << part;
  // Without the transient truth the section says why; a truth of another run is an error naming it.
  fs::rename(dir / "transient_truth.csv", dir / "elsewhere.csv");
  ASSERT_EQ(with({"--evaluate", "--static-floor"}).first, 0);
  const std::string skipped = read_text(dir / "out" / "report.md");
  EXPECT_NE(skipped.find("Not measured: the noise-free truth `" + (dir / "transient_truth.csv").generic_string() + "` is not there"),
            std::string::npos)
      << skipped;
  EXPECT_EQ(skipped.find("static map of the measured"), std::string::npos) << "the old section is replaced";
  {
    const std::string text = read_text(dir / "elsewhere.csv");
    std::ofstream(dir / "transient_truth.csv") << text.substr(0, text.find('\n', text.size() / 2) + 1);  // half the lines
  }
  const auto [rc, err] = with({"--evaluate", "--static-floor"});
  EXPECT_EQ(rc, 1);
  EXPECT_NE(err.find((dir / "transient_truth.csv").string()), std::string::npos) << err;
  // A NaN in a truth file is an error naming the file, the column and the data row.
  {
    std::istringstream in(read_text(dir / "elsewhere.csv"));
    std::ostringstream out;
    std::string line;
    for (int i = 0; std::getline(in, line); ++i) {
      if (i == 3 + 10) {  // two comment lines, names, units, then data row 10: its NOx (the fourth field) NaN
        std::size_t at = 0;
        for (int field = 0; field < 3; ++field) at = line.find(',', at) + 1;
        line = line.substr(0, at) + "nan" + line.substr(line.find(',', at));
      }
      out << line << '\n';
    }
    std::ofstream(dir / "transient_truth.csv") << out.str();
  }
  const auto [rc_nan, err_nan] = with({"--evaluate", "--static-floor"});
  EXPECT_EQ(rc_nan, 1);
  EXPECT_NE(err_nan.find((dir / "transient_truth.csv").string() + ": column 'NOx', data row 10: value is NaN"), std::string::npos)
      << err_nan;
}

TEST(StaticFloor, TheTruthFilesAreReadThroughTheDatasetsColumnMap) {
  // `dyno --truth` writes the truth with the dataset's own column names: a mapped dataset's truth is mapped alike, in
  // the error against the truth and in the floor (the truth section looked the model name up).
  const dieselmpc::test_support::Scratch dir("static_floor_map");
  write_cell(dir.path(), "nox_ppm");
  const std::vector<std::string> args = {"train", "--steady-state", (dir / "steady.csv").string(), "--transient",
                                         (dir / "transient.csv").string(), "--out", (dir / "out").string(),
                                         "--candidates", "a,b", "--inputs", "a,b", "--map", "NOx=nox_ppm", "--epsilon", "0",
                                         "--hidden=8", "--epochs", "1", "--quiet", "--transient-split", "blocks"};
  testing::internal::CaptureStdout();
  testing::internal::CaptureStderr();
  const int trained = dieselmpc::test_support::run_dieselmpc(args);
  std::vector<std::string> evaluate = args;
  evaluate.insert(evaluate.end(), {"--evaluate", "--static-floor"});
  const int evaluated = dieselmpc::test_support::run_dieselmpc(evaluate);
  (void)testing::internal::GetCapturedStdout();
  const std::string err = testing::internal::GetCapturedStderr();
  ASSERT_EQ(trained, 0) << err;
  ASSERT_EQ(evaluated, 0) << err;
  const std::string report = read_text(dir / "out" / "report.md");
  EXPECT_NE(report.find("## Test error against the noise-free truth"), std::string::npos) << report;
  EXPECT_NE(report.find("static map of the measured 2 inputs"), std::string::npos) << report;
}

}  // namespace

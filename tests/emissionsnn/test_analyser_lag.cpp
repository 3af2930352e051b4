// Training against the analysers' dynamics (`train --analyser-lag`, docs/emissionsnn.md): the 10 Hz filter that
// maps engine-out values to time-aligned readings, checked against the test cell's own instrument model
// (dyno::AnalyserDynamics, integrated exactly at any sample time: a second implementation), the header parsing
// against the shipped dataset, and the trainer on a synthetic cell where the engine value is a known function
// of the inputs and only its lagged reading is seen: the lagged loss recovers the engine value, the static one
// cannot; and the trainer's gradient against central differences of its own loss (and that loss against apply_lag)
// at the segments' starts and ends.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <vector>

#include "dieselmpc/dyno/sensors.hpp"
#include "dieselmpc/test_paths.hpp"
#include "dieselmpc/train/analyser_lag.hpp"

namespace fs = std::filesystem;
namespace tr = dieselmpc::train;
namespace dy = dieselmpc::dyno;

namespace {

const fs::path kRoot = DMPC_TEST_SOURCE_DIR;

// A signal with steps, ramps and wiggles, sampled at 10 Hz.
std::vector<double> engine_signal(std::size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<double> e(n);
  double level = 300;
  for (std::size_t i = 0; i < n; ++i) {
    if (u(rng) < 0.05) level = 50 + 1500 * u(rng);  // a step between two samples
    e[i] = level + 40 * std::sin(0.7 * static_cast<double>(i)) + 20 * u(rng);
  }
  return e;
}

// The aligned reading of row i, by the test cell's instrument: AnalyserDynamics fed every 10 Hz sample (linear in
// between, exact), read at t_i + shift (dieselmpc dyno moves each reading earlier by the shift).
std::vector<double> cell_aligned_reading(const std::vector<double>& e, const dy::AnalyserSpec& spec, double h) {
  dy::AnalyserDynamics a("test", spec);
  const std::size_t shift = static_cast<std::size_t>(std::floor((spec.transport_delay_s + spec.time_constant_s) / h + 1e-9));
  a.initialize(0.0, e[0]);
  std::vector<double> read(e.size());
  read[0] = a.reading();
  for (std::size_t i = 1; i < e.size(); ++i) read[i] = a.update(static_cast<double>(i) * h, e[i]);
  std::vector<double> aligned(e.size() - shift);
  for (std::size_t i = 0; i < aligned.size(); ++i) aligned[i] = read[i + shift];
  return aligned;
}

void expect_filter_matches_cell(const dy::AnalyserSpec& spec, double tail, double tol_rel) {
  const double h = 0.1;
  const std::vector<double> e = engine_signal(3000, 7);
  const std::vector<double> cell = cell_aligned_reading(e, spec, h);
  const double shift = std::floor((spec.transport_delay_s + spec.time_constant_s) / h + 1e-9) * h;
  const tr::LagFilter f = tr::lag_filter({spec.transport_delay_s, spec.time_constant_s, shift}, h, tail);
  tr::Segments seg;
  seg.first.assign(e.size(), 0);
  seg.last.assign(e.size(), e.size() - 1);
  Eigen::MatrixXd engine(1, static_cast<Eigen::Index>(e.size()));
  for (std::size_t i = 0; i < e.size(); ++i) engine(0, static_cast<Eigen::Index>(i)) = e[i];
  const Eigen::MatrixXd lagged = tr::apply_lag(engine, {f}, seg);
  double worst = 0;
  // Rows whose window lies inside the signal (the first rows see the held start value, as the cell does too).
  for (std::size_t i = 0; i < cell.size(); ++i) worst = std::max(worst, std::abs(lagged(0, static_cast<Eigen::Index>(i)) - cell[i]));
  EXPECT_LT(worst, tol_rel * 1500) << "taps " << f.taps.size() << ", future " << f.future;
  double sum = 0;
  for (double t : f.taps) sum += t;
  EXPECT_NEAR(sum, 1.0, 1e-12);
}

}  // namespace

TEST(AnalyserLag, TheFilterIsTheTestCellsCldExactly) {
  // CLD: 0.2 s delay, 0.35 s lag, aligned by 0.5 s: the reading leads the engine by 0.3 s, three whole samples.
  expect_filter_matches_cell(dy::default_nox_analyser(), 1e-12, 1e-9);
}

TEST(AnalyserLag, TheFilterIsTheTestCellsOpacimeterExactly) {
  // Opacimeter: 0.15 s + 0.10 s, aligned by 0.2 s: a lead of half a sample (interpolated, as the cell's linear hold).
  expect_filter_matches_cell(dy::default_opacimeter(), 1e-12, 1e-9);
}

TEST(AnalyserLag, TheTruncatedFilterStaysWithinItsTail) {
  // The default tail (1e-3): the error is at most the tail's weight times the signal's range (1500 + wiggles).
  expect_filter_matches_cell(dy::default_nox_analyser(), 1e-3, 1.2e-3);
  const tr::LagFilter f = tr::lag_filter({0.2, 0.35, 0.5}, 0.1);
  EXPECT_EQ(f.future, 3);
  // a = exp(-0.1/0.35) per sample: the weight left after K samples is ~a^K, below 1e-3 after ~24.
  EXPECT_GE(f.taps.size(), 20u);
  EXPECT_LE(f.taps.size(), 30u);
}

TEST(AnalyserLag, NoLagAndNoLeadIsTheIdentity) {
  const tr::LagFilter f = tr::lag_filter({0.2, 0.0, 0.2}, 0.1);
  ASSERT_EQ(f.taps.size(), 1u);
  EXPECT_EQ(f.future, 0);
  EXPECT_DOUBLE_EQ(f.taps[0], 1.0);
}

TEST(AnalyserLag, ConstantsComeFromTheShippedDatasetsHeader) {
  const fs::path ts = kRoot / "resources/dyno/transient.csv";
  const auto nox = tr::analyser_lag(ts, "NOx"), soot = tr::analyser_lag(ts, "soot");
  ASSERT_TRUE(nox && soot);
  // What the test cell defines (sensors.cpp) and writes into the header.
  EXPECT_DOUBLE_EQ(nox->delay_s, dy::default_nox_analyser().transport_delay_s);
  EXPECT_DOUBLE_EQ(nox->time_constant_s, dy::default_nox_analyser().time_constant_s);
  EXPECT_DOUBLE_EQ(nox->shift_s, 0.5);
  EXPECT_DOUBLE_EQ(soot->delay_s, dy::default_opacimeter().transport_delay_s);
  EXPECT_DOUBLE_EQ(soot->time_constant_s, dy::default_opacimeter().time_constant_s);
  EXPECT_DOUBLE_EQ(soot->shift_s, 0.2);
  EXPECT_FALSE(tr::analyser_lag(ts, "CO2"));
}

TEST(AnalyserLag, SegmentsAndBadHeadersAreReadOrNamed) {
  const fs::path dir = fs::temp_directory_path() / "dmpc_test_analyser_lag";
  fs::create_directories(dir);
  const fs::path f = dir / "t.csv";
  std::ofstream(f) << "# closed loop: from t = 0.5 s, 2 segments of 0.2 s in x.ssd\n"
                      "# sensor NOx [ppm]: CLD (cell.NOx); delay 0.2 s, lag abc s, noise sd 3 ppm + 1 % of reading\n"
                      "time,NOx\ns,ppm\n";
  std::vector<double> time;
  for (int i = 0; i < 11; ++i) time.push_back(0.1 * i);
  const tr::Segments s = tr::transient_segments(f, time);
  // Rows 0-4 the open-loop program, 5-7 (0.5-0.7 s) and 8-10 (0.8-1.0 s) the segments.
  EXPECT_EQ(s.first[4], 0u);
  EXPECT_EQ(s.last[4], 4u);
  EXPECT_EQ(s.first[6], 5u);
  EXPECT_EQ(s.last[6], 7u);
  EXPECT_EQ(s.first[10], 8u);
  EXPECT_EQ(s.last[10], 10u);
  try {
    (void)tr::analyser_lag(f, "NOx");
    FAIL() << "an unreadable lag was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("t.csv"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("lag abc"), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
}

TEST(AnalyserLag, TheLaggedLossRecoversTheEngineValueTheStaticLossCannot) {
  // A synthetic cell: two inputs moving fast (steps every few samples), the engine value a known function of
  // them, the reading that value through the CLD (by the cell's AnalyserDynamics, not by the filter under test).
  const double h = 0.1;
  const std::size_t n = 4000;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::MatrixXd x(2, static_cast<Eigen::Index>(n));
  double a = 0, b = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (i % 4 == 0) a = u(rng);
    b = 0.9 * b + 0.3 * u(rng);
    x(0, static_cast<Eigen::Index>(i)) = a;
    x(1, static_cast<Eigen::Index>(i)) = b;
  }
  std::vector<double> e(n);
  for (std::size_t i = 0; i < n; ++i) e[i] = 1.0 + 0.8 * x(0, static_cast<Eigen::Index>(i)) + 0.4 * x(1, static_cast<Eigen::Index>(i)) * x(1, static_cast<Eigen::Index>(i));
  const dy::AnalyserSpec cld = dy::default_nox_analyser();
  const std::vector<double> reading = cell_aligned_reading(e, cld, h);
  const std::size_t m = reading.size();  // the last rows have no aligned reading
  tr::LaggedTransient lt;
  lt.X = x.leftCols(static_cast<Eigen::Index>(m)).cast<float>();
  lt.Y.resize(1, static_cast<Eigen::Index>(m));
  for (std::size_t i = 0; i < m; ++i) lt.Y(0, static_cast<Eigen::Index>(i)) = static_cast<float>(reading[i]);
  for (std::size_t i = 0; i < m; ++i) (i % 5 == 0 ? lt.val_rows : lt.train_rows).push_back(i);
  lt.segments.first.assign(m, 0);
  lt.segments.last.assign(m, m - 1);
  lt.filters = {tr::lag_filter({cld.transport_delay_s, cld.time_constant_s, 0.5}, h)};
  lt.block_rows = 32;

  tr::TrainOptions opts;
  opts.optimizer = tr::Optimizer::Adam;
  opts.lr = 3e-3f;
  opts.epochs = 60;
  opts.lr_step = 20;
  opts.batch = 20;
  auto fresh = [] {
    tr::Mlp net = tr::Mlp::zeros({2, 32, 32, 1}, tr::Activation::Relu, tr::Activation::Linear);
    tr::Rng r(1, tr::RngStream::Init);
    tr::init_like_pytorch(net, r);
    return net;
  };
  const Eigen::MatrixXf none(2, 0), none_y(1, 0);
  tr::Mlp lagged_net = fresh();
  const auto hist = tr::train_lagged(lagged_net, lt, none, none_y, none, none_y, opts);
  // The static loss on the same training rows: inputs against their readings.
  Eigen::MatrixXf Xs(2, static_cast<Eigen::Index>(lt.train_rows.size())), Ys(1, Xs.cols());
  for (std::size_t k = 0; k < lt.train_rows.size(); ++k) {
    Xs.col(static_cast<Eigen::Index>(k)) = lt.X.col(static_cast<Eigen::Index>(lt.train_rows[k]));
    Ys.col(static_cast<Eigen::Index>(k)) = lt.Y.col(static_cast<Eigen::Index>(lt.train_rows[k]));
  }
  tr::Mlp static_net = fresh();
  (void)tr::train(static_net, Xs, Ys, none, none_y, opts);

  // Engine-out error on the validation rows.
  auto engine_mae = [&](const tr::Mlp& net) {
    const Eigen::MatrixXf p = tr::predict(net, lt.X);
    double s = 0;
    for (std::size_t i : lt.val_rows) s += std::abs(p(0, static_cast<Eigen::Index>(i)) - e[i]);
    return s / static_cast<double>(lt.val_rows.size());
  };
  const double mae_lagged = engine_mae(lagged_net), mae_static = engine_mae(static_net);
  // The engine value's spread is ~0.5; the static network fits the smoothed reading and is off on every step.
  EXPECT_LT(mae_lagged, 0.03) << "static " << mae_static;
  EXPECT_GT(mae_static, 4 * mae_lagged) << "lagged " << mae_lagged;
  // Its validation loss is the lagged prediction against the readings, so it falls as the fit improves.
  EXPECT_LT(hist.back().val_loss, 0.05 * hist.front().val_loss);

  // The unlagged comparison's weight (--lag-static-weight) moves the result towards the static fit: with a weight
  // far above the lag's gain the engine-out estimate is the smoothed reading again.
  tr::LaggedTransient heavy = lt;
  heavy.static_weight = 100.0;
  tr::Mlp heavy_net = fresh();
  (void)tr::train_lagged(heavy_net, heavy, none, none_y, none, none_y, opts);
  const double mae_heavy = engine_mae(heavy_net);
  EXPECT_GT(mae_heavy, 0.5 * mae_static) << "lagged " << mae_lagged << ", static " << mae_static;
  heavy.static_weight = -1.0;
  EXPECT_THROW((void)tr::train_lagged(heavy_net, heavy, none, none_y, none, none_y, opts), std::invalid_argument);
}

namespace {

// The trainer does not expose the lagged loss and its gradient on their own, so they are read through its
// smallest seam: one epoch of train_lagged with a single block carrying training rows (one optimisation step),
// plain SGD (no momentum) and a learning rate of 1, so the step moves every parameter by exactly minus the
// gradient the trainer computed; the epoch's train_loss is the loss at the parameters before the step.
// The hidden layer is linear so the loss is a polynomial of the parameters and central differences are
// accurate to O(eps^2) (ReLU's backward() is checked in test_mlp_trainer.cpp).
struct LaggedStep {
  double loss;
  std::vector<float> gradient;  // layer by layer, W (column-major) then b
};

std::vector<float*> parameters(tr::Mlp& net) {
  std::vector<float*> p;
  for (std::size_t l = 0; l < net.layers(); ++l) {
    for (Eigen::Index k = 0; k < net.W[l].size(); ++k) p.push_back(net.W[l].data() + k);
    for (Eigen::Index k = 0; k < net.b[l].size(); ++k) p.push_back(net.b[l].data() + k);
  }
  return p;
}

LaggedStep lagged_step(const tr::Mlp& net, const tr::LaggedTransient& lt, const Eigen::MatrixXf& Xs, const Eigen::MatrixXf& Ys) {
  tr::TrainOptions opts;
  opts.optimizer = tr::Optimizer::Sgd;
  opts.momentum = 0.0f;
  opts.lr = 1.0f;
  opts.lr_step = 0;
  opts.epochs = 1;
  const Eigen::MatrixXf none_x(Xs.rows(), 0), none_y(Ys.rows(), 0);
  tr::Mlp before = net, after = net;
  const auto hist = tr::train_lagged(after, lt, Xs, Ys, none_x, none_y, opts);
  LaggedStep s{hist.at(0).train_loss, {}};
  const std::vector<float*> p0 = parameters(before), p1 = parameters(after);
  for (std::size_t k = 0; k < p0.size(); ++k) s.gradient.push_back(*p0[k] - *p1[k]);
  return s;
}

// The loss by a second route: apply_lag (the documented hold of a segment's first / last value) on the whole
// sequence's predictions in double, the unlagged term and the static rows, averaged over the step's elements.
double reference_loss(const tr::Mlp& net, const tr::LaggedTransient& lt, const Eigen::MatrixXf& Xs, const Eigen::MatrixXf& Ys) {
  const Eigen::MatrixXd pred = tr::predict(net, lt.X).cast<double>();
  const Eigen::MatrixXd lagged = tr::apply_lag(pred, lt.filters, lt.segments);
  double sq = 0;
  for (std::size_t i : lt.train_rows)
    for (Eigen::Index o = 0; o < pred.rows(); ++o) {
      const Eigen::Index c = static_cast<Eigen::Index>(i);
      sq += std::pow(lagged(o, c) - lt.Y(o, c), 2) + lt.static_weight * std::pow(pred(o, c) - lt.Y(o, c), 2);
    }
  sq += (tr::predict(net, Xs).cast<double>() - Ys.cast<double>()).squaredNorm();
  return sq / (static_cast<double>(lt.train_rows.size() + static_cast<std::size_t>(Xs.cols())) * static_cast<double>(pred.rows()));
}

// Central differences of the trainer's loss against the gradient its step applied, for every parameter.
void expect_gradient_matches_loss(const tr::LaggedTransient& lt, const Eigen::MatrixXf& Xs, const Eigen::MatrixXf& Ys) {
  tr::Mlp net = tr::Mlp::zeros({3, 5, 2}, tr::Activation::Linear, tr::Activation::Linear);
  tr::Rng r(4, tr::RngStream::Init);
  tr::init_like_pytorch(net, r);
  const LaggedStep at = lagged_step(net, lt, Xs, Ys);
  EXPECT_NEAR(at.loss, reference_loss(net, lt, Xs, Ys), 1e-5 * at.loss);
  const std::size_t np = at.gradient.size();
  ASSERT_EQ(np, 3u * 5 + 5 + 5 * 2 + 2);
  double largest = 0;
  for (float g : at.gradient) largest = std::max(largest, static_cast<double>(std::abs(g)));
  ASSERT_GT(largest, 1e-2);  // a loss far from its minimum: the comparison is not between two zeros
  const float eps = 1e-2f;
  double worst = 0;
  std::size_t worst_k = 0;
  std::vector<double> fd(np);
  for (std::size_t k = 0; k < np; ++k) {
    tr::Mlp plus = net, minus = net;
    *parameters(plus)[k] += eps;
    *parameters(minus)[k] -= eps;
    const double step = static_cast<double>(*parameters(plus)[k]) - static_cast<double>(*parameters(minus)[k]);
    fd[k] = (lagged_step(plus, lt, Xs, Ys).loss - lagged_step(minus, lt, Xs, Ys).loss) / step;
    const double err = std::abs(fd[k] - static_cast<double>(at.gradient[k]));
    if (err > worst) {
      worst = err;
      worst_k = k;
    }
  }
  // Float forward pass, loss summed in double: the differences' rounding is ~1e-7 L / eps, their truncation
  // ~eps^2 L''' ; both far below 1e-3 of the largest component.
  EXPECT_LT(worst, 1e-3 * largest) << "parameter " << worst_k << ": analytic " << at.gradient[worst_k] << ", central difference "
                                   << fd[worst_k] << " (largest component " << largest << ")";
}

// Two short segments (rows 0-19 and 20-33) of three inputs, two outputs: the CLD's filter (3 samples ahead,
// ~14 taps at the coarser tail) and the opacimeter's (half a sample ahead, interpolated), so a block's context
// is clamped at its segment's start and end; blocks of 6 rows, a non-zero unlagged weight, three static rows.
tr::LaggedTransient two_segments() {
  const std::size_t n = 34, first_segment_rows = 20;
  std::mt19937 rng(11);
  std::normal_distribution<float> z(0.0f, 1.0f);
  tr::LaggedTransient lt;
  lt.X.resize(3, static_cast<Eigen::Index>(n));
  lt.Y.resize(2, static_cast<Eigen::Index>(n));
  for (Eigen::Index i = 0; i < lt.X.size(); ++i) lt.X.data()[i] = z(rng);
  for (Eigen::Index i = 0; i < lt.Y.size(); ++i) lt.Y.data()[i] = z(rng);
  for (std::size_t i = 0; i < n; ++i) {
    lt.segments.first.push_back(i < first_segment_rows ? 0 : first_segment_rows);
    lt.segments.last.push_back(i < first_segment_rows ? first_segment_rows - 1 : n - 1);
  }
  lt.filters = {tr::lag_filter({0.2, 0.35, 0.5}, 0.1, 1e-2), tr::lag_filter({0.15, 0.10, 0.2}, 0.1, 1e-2)};
  lt.block_rows = 6;
  lt.static_weight = 0.7;
  return lt;
}

}  // namespace

TEST(AnalyserLag, TheLaggedGradientMatchesCentralDifferencesAtSegmentBoundaries) {
  tr::LaggedTransient lt = two_segments();
  ASSERT_EQ(lt.filters[0].future, 3);
  ASSERT_EQ(lt.filters[1].future, 1);
  ASSERT_GT(lt.filters[0].past(), 12);  // reaches past the start of segment 1 from the block below
  std::mt19937 rng(5);
  std::normal_distribution<float> z(0.0f, 1.0f);
  Eigen::MatrixXf Xs(3, 3), Ys(2, 3);
  for (Eigen::Index i = 0; i < Xs.size(); ++i) Xs.data()[i] = z(rng);
  for (Eigen::Index i = 0; i < Ys.size(); ++i) Ys.data()[i] = z(rng);
  {
    SCOPED_TRACE("block 12-17 of segment 0-19: row 17's CLD reading reaches rows 18-20, held at row 19");
    lt.train_rows = {12, 14, 15, 17};
    expect_gradient_matches_loss(lt, Xs, Ys);
  }
  {
    SCOPED_TRACE("block 20-25 at the start of segment 20-33: every reading's past is held at row 20");
    lt.train_rows = {20, 21, 23, 25};
    expect_gradient_matches_loss(lt, Xs, Ys);
  }
  {
    SCOPED_TRACE("the last block 32-33 of the sequence, clamped at both ends, no static rows");
    lt.train_rows = {32, 33};
    expect_gradient_matches_loss(lt, Xs.leftCols(0), Ys.leftCols(0));
  }
}

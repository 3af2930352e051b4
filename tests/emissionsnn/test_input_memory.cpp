// The network's memory (`train --input-lags`, train/input_memory.hpp, emissionsnn/first_order_lag.hpp): the lag
// update against the ODE integrated by RK4 at 1 ms (a second implementation) for held and ramped inputs; the
// transient column's lag per segment, each started settled; the names and the recorded pattern; and `train` on a
// synthetic cell whose truth depends on a state that follows an input through a 1 s lag: with --input-lags 1 the
// held-out error falls to near the noise, without it it stays several times above, and --evaluate re-derives it.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <tuple>
#include <string>
#include <vector>

#include "dieselmpc/emissionsnn/first_order_lag.hpp"
#include "dieselmpc/nnweights/weights_file.hpp"
#include "dieselmpc/test_support/command.hpp"
#include "dieselmpc/test_support/scratch.hpp"
#include "dieselmpc/train/input_memory.hpp"

namespace tr = dieselmpc::train;
namespace nn = dieselmpc::nn;
namespace fs = std::filesystem;

namespace {

// tau y' = x(t) - y over [0, h], x linear from x0 to x1, by classic RK4 at 1 ms (error below 1e-7 here).
double rk4_lag(double y, double x0, double x1, double h, double tau) {
  const int n = static_cast<int>(std::lround(h / 1e-3));
  const double dt = h / n;
  auto f = [&](double t, double v) { return (x0 + (x1 - x0) * t / h - v) / tau; };
  for (int i = 0; i < n; ++i) {
    const double t = i * dt;
    const double k1 = f(t, y), k2 = f(t + dt / 2, y + dt / 2 * k1), k3 = f(t + dt / 2, y + dt / 2 * k2), k4 = f(t + dt, y + dt * k3);
    y += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
  }
  return y;
}

TEST(InputMemory, TheLagStepIsTheOdesSolutionForHeldAndRampedInputs) {
  for (double tau : {0.05, 0.3, 2.0})
    for (double h : {0.01, 0.1, 0.5}) {
      EXPECT_NEAR(nn::first_order_lag_step(3.0, 10.0, 10.0, h, tau), rk4_lag(3.0, 10.0, 10.0, h, tau), 1e-7) << tau << " " << h;
      EXPECT_NEAR(nn::first_order_lag_step(3.0, -4.0, 12.0, h, tau), rk4_lag(3.0, -4.0, 12.0, h, tau), 1e-7) << tau << " " << h;
    }
  EXPECT_EQ(nn::first_order_lag_step(3.0, 1.0, 5.0, 0.0, 0.3), 3.0) << "no time, no change";
  EXPECT_EQ(nn::first_order_lag_step(7.0, 7.0, 7.0, 0.1, 0.3), 7.0) << "settled stays settled";
  // Two half intervals of a ramp are one interval (the state carries everything).
  const double half = nn::first_order_lag_step(nn::first_order_lag_step(0.0, 0.0, 1.0, 0.05, 0.3), 1.0, 2.0, 0.05, 0.3);
  EXPECT_NEAR(half, nn::first_order_lag_step(0.0, 0.0, 2.0, 0.1, 0.3), 1e-12);
}

TEST(InputMemory, TheColumnsLagStartsSettledInEverySegment) {
  const std::vector<double> time{0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6};
  const std::vector<double> x{1, 1, 5, 5, 8, 8, 2};
  tr::Segments seg;
  seg.first = {0, 0, 0, 0, 4, 4, 4};  // two runs: rows 0-3 and 4-6
  seg.last = {3, 3, 3, 3, 6, 6, 6};
  const std::vector<double> y = tr::lag_column(x, time, seg, 0.3);
  EXPECT_EQ(y[0], 1.0);
  EXPECT_EQ(y[1], 1.0);
  EXPECT_NEAR(y[2], rk4_lag(1.0, 1.0, 5.0, 0.1, 0.3), 1e-9);
  EXPECT_NEAR(y[3], rk4_lag(y[2], 5.0, 5.0, 0.1, 0.3), 1e-9);
  EXPECT_EQ(y[4], 8.0) << "the second run starts settled at its first value";
  EXPECT_NEAR(y[6], rk4_lag(8.0, 8.0, 2.0, 0.1, 0.3), 1e-9);
  EXPECT_THROW(tr::lag_column({1, 2}, time, seg, 0.3), std::runtime_error);
}

TEST(InputMemory, NamesAndTheRecordedPattern) {
  const auto m = tr::lagged_inputs({"p_im", "u_egr"}, {0.3, 2});
  ASSERT_EQ(m.size(), 4u);
  EXPECT_EQ(m[0].name, "p_im_lag0.3s");
  EXPECT_EQ(m[1].name, "u_egr_lag0.3s");
  EXPECT_EQ(m[3].name, "u_egr_lag2s");
  EXPECT_EQ(m[3].source, "u_egr");
  EXPECT_THROW(tr::lagged_inputs({"p_im"}, {0.3, 0.3}), std::runtime_error);
  EXPECT_THROW(tr::lagged_inputs({"p_im"}, {-1}), std::runtime_error);
  EXPECT_TRUE(tr::lagged_inputs({"p_im"}, {}).empty());

  nn::NetworkWeights w = nn::make_network({6, 2, 1}, nn::Activation::Relu, nn::Activation::Linear);
  w.inputs = {{"p_im", "kPa", 0, 1}, {"u_egr", "%", 0, 1}};
  for (const auto& l : m) {
    w.inputs.push_back({l.name, l.source == "p_im" ? "kPa" : "%", 0, 1});
    w.inputs.back().lag_source = l.source;
    w.inputs.back().lag_tau_s = l.tau_s;
  }
  EXPECT_EQ(tr::recorded_input_lags(w, "w"), (std::vector<double>{0.3, 2}));
  std::swap(w.inputs[2], w.inputs[3]);  // not the order train writes: it could not be re-derived
  EXPECT_THROW(tr::recorded_input_lags(w, "w"), std::runtime_error);
  w.inputs.resize(2);
  EXPECT_TRUE(tr::recorded_input_lags(w, "w").empty());
}

// The synthetic cell (10 Hz): a held 0.5-3 s then stepped (and ramped within a sample), b drifting; a hidden state s
// that follows a through a first-order lag of 1 s (integrated by RK4, not by the code under test). Truth NOx =
// 3 b + 4 (s - a), soot = 1 + 0.5 NOx; readings = truth + noise sd 0.05, no analyser lag. Steady-state points: s = a.
// Two runs, as the dyno's open-loop program and one closed-loop segment (each started settled, `# closed loop:`), and
// `<name>_truth.csv` beside each file (the noise-free outputs), so an evaluation has every section.
void write_cell(const fs::path& dir) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, 0.05);
  const std::string columns = "time,a,b,NOx,soot\ns,1,1,ppm,%\n";
  const std::string sensors = "# sensor NOx [ppm]: test analyser; delay 0 s, lag 0 s, noise sd 0.05 ppm + 0 % of reading\n"
                              "# sensor soot [%]: test analyser; delay 0 s, lag 0 s, noise sd 0.05 % + 0 % of reading\n";
  std::ofstream ts(dir / "transient.csv"), tt(dir / "transient_truth.csv"), ss(dir / "steady.csv"), st(dir / "steady_truth.csv");
  ts << sensors << "# closed loop: from t = 300 s, 1 segments of 299.9 s\n" << columns;
  tt << columns;
  ss << sensors << columns;
  st << columns;
  double a = 0.5, s = 0.5, hold = 0;
  for (int i = 0; i < 6000; ++i) {
    const double b = std::sin(0.0013 * i) + 0.3 * std::sin(0.011 * i);
    double a_next = a;
    if ((hold -= 0.1) <= 0) {
      a_next = u(rng);
      hold = 0.5 + 2.5 * u(rng);
    }
    s = i == 3000 ? a_next : (i > 0 ? rk4_lag(s, a, a_next, 0.1, 1.0) : s);  // the second run starts settled
    a = a_next;
    const double nox = 3 * b + 4 * (s - a);
    ts << 0.1 * i << ',' << a << ',' << b << ',' << nox + noise(rng) << ',' << 1 + 0.5 * nox + noise(rng) << '\n';
    tt << 0.1 * i << ',' << a << ',' << b << ',' << nox << ',' << 1 + 0.5 * nox << '\n';
  }
  for (int p = 0; p < 400; ++p) {
    const double pa = u(rng), pb = 2.6 * u(rng) - 1.3;
    ss << p << ',' << pa << ',' << pb << ',' << 3 * pb + noise(rng) / 17 << ',' << 1 + 1.5 * pb + noise(rng) / 17 << '\n';
    st << p << ',' << pa << ',' << pb << ',' << 3 * pb << ',' << 1 + 1.5 * pb << '\n';
  }
}

// The report's row of `part` ("all transient test rows") for NOx: its last cell, the exact model's multiple of the floor.
double exact_model_nox(const std::string& report, const std::string& part) {
  const std::size_t at = report.find("| " + part + " | ");
  if (at == std::string::npos) return -1;
  const std::size_t end = report.find('\n', at);
  const std::string line = report.substr(at, end - at);
  if (line.find("NOx") == std::string::npos) return -1;
  const std::size_t last = line.rfind(" | ", line.size() - 3);
  return std::stod(line.substr(last + 3));
}

double transient_nox_mae(const fs::path& metrics_csv) {
  std::ifstream in(metrics_csv);
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("\"transient\",NOx,", 0) == 0) {
      std::stringstream f(line);
      std::string field;
      for (int k = 0; k < 5; ++k) std::getline(f, field, ',');
      return std::stod(field);
    }
  ADD_FAILURE() << "no transient NOx row in " << metrics_csv;
  return 0;
}

TEST(InputMemory, ANetworkWithMemoryLearnsALaggedStateThatAStaticOneCannot) {
  const dieselmpc::test_support::Scratch dir("input_memory");
  write_cell(dir.path());
  auto train = [&](const std::string& out, std::vector<std::string> extra) {
    std::vector<std::string> a = {"train", "--steady-state", (dir / "steady.csv").string(), "--transient",
                                  (dir / "transient.csv").string(), "--out", (dir / out).string(), "--candidates", "a,b",
                                  "--inputs", "a,b", "--epsilon", "0", "--hidden", "32,16", "--epochs", "60",
                                  "--lr-step", "20", "--transient-split", "blocks", "--quiet"};
    a.insert(a.end(), extra.begin(), extra.end());
    testing::internal::CaptureStdout();
    const int rc = dieselmpc::test_support::run_dieselmpc(a);
    (void)testing::internal::GetCapturedStdout();
    return rc;
  };
  ASSERT_EQ(train("static", {}), 0);
  ASSERT_EQ(train("memory", {"--input-lags", "1"}), 0);
  const double floor = std::sqrt(2.0 / std::acos(-1.0)) * 0.05;
  const double e_static = transient_nox_mae(dir / "static" / "metrics.csv"), e_memory = transient_nox_mae(dir / "memory" / "metrics.csv");
  std::cout << "held-out transient NOx MAE: static " << e_static / floor << "x the floor, with memory " << e_memory / floor << "x\n";
  EXPECT_GT(e_static, 4 * floor) << "the hidden state is out of a static network's reach";
  EXPECT_LT(e_memory, 2 * floor) << "the lagged input carries the state: down to the noise (1.23x measured)";
  EXPECT_LT(e_memory, 0.5 * e_static);
  const nn::NetworkWeights w = nn::read_weights(dir / "memory" / "emissions_nn.weights");
  ASSERT_EQ(w.inputs.size(), 4u);
  EXPECT_EQ(w.inputs[2].name, "a_lag1s");
  EXPECT_EQ(w.inputs[2].lag_source, "a");
  EXPECT_EQ(w.inputs[3].lag_tau_s, 1.0);
  // --evaluate re-derives the lagged inputs from the weights (no --input-lags on its command line), with every
  // section: the truth, the exact model's column (readings = truth + noise here: about 1x), the static-map floor of
  // the measured inputs (no estimator check: the network is not a static map).
  auto evaluate = [&](std::vector<std::string> extra) {
    std::vector<std::string> a = {"train", "--steady-state", (dir / "steady.csv").string(), "--transient",
                                  (dir / "transient.csv").string(), "--out", (dir / "eval").string(), "--weights",
                                  (dir / "memory" / "emissions_nn.weights").string(), "--candidates", "a,b", "--inputs", "a,b",
                                  "--epsilon", "0", "--evaluate", "--static-floor"};
    a.insert(a.end(), extra.begin(), extra.end());
    testing::internal::CaptureStdout();
    testing::internal::CaptureStderr();
    const int rc = dieselmpc::test_support::run_dieselmpc(a);
    return std::make_tuple(rc, testing::internal::GetCapturedStdout(), testing::internal::GetCapturedStderr());
  };
  const auto [rc, log, err] = evaluate({});
  ASSERT_EQ(rc, 0) << log << err;
  EXPECT_NE(log.find("input memory: 2 lagged inputs"), std::string::npos) << log;
  const std::string report = dieselmpc::test_support::read_text(dir / "eval" / "report.md");
  const double exact = exact_model_nox(report, "all transient test rows");
  EXPECT_GT(exact, 0.85) << report;
  EXPECT_LT(exact, 1.15) << report;
  EXPECT_NE(report.find("static map of the measured 2 inputs (what the network sees, besides their lags)"), std::string::npos)
      << report;
  EXPECT_NE(report.find("the estimator check (the network has memory"), std::string::npos) << report;
  // Other lags on the command line than the weights': refused, naming the file.
  const auto [rc_other, log_other, err_other] = evaluate({"--input-lags", "0.5"});
  EXPECT_EQ(rc_other, 1);
  EXPECT_NE(err_other.find("--input-lags: " + (dir / "memory" / "emissions_nn.weights").string()), std::string::npos) << err_other;
}

TEST(InputMemory, ATimeThatDoesNotIncreaseOrALagAmongTheMeasuredInputsIsNamed) {
  tr::Segments seg;
  seg.first = {0, 0, 0};
  seg.last = {2, 2, 2};
  try {
    tr::lag_column({1, 2, 3}, {0, 0.1, 0.1}, seg, 0.3);
    ADD_FAILURE() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("data row 3"), std::string::npos) << e.what();
  }
  nn::NetworkWeights w = nn::make_network({3, 2, 1}, nn::Activation::Relu, nn::Activation::Linear);
  w.inputs = {{"p_im", "kPa", 0, 1}, {"p_im_lag0.3s", "kPa", 0, 1}, {"u_egr", "%", 0, 1}};  // a lag between measured ones
  w.inputs[1].lag_source = "p_im";
  w.inputs[1].lag_tau_s = 0.3;
  EXPECT_THROW(tr::recorded_input_lags(w, "w"), std::runtime_error);
}

}  // namespace

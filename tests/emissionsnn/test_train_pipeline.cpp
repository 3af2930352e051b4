// The train step end to end on small hand-made CSV datasets, and the CLI entry function.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <unistd.h>
#include <vector>

#include "dieselmpc/emissionsnn/mlp_inference.hpp"
#include "dieselmpc/nnweights/crc32.hpp"
#include "dieselmpc/cli/cli.hpp"
#include "dieselmpc/train/train_pipeline.hpp"
#include "dieselmpc/test_support/scratch.hpp"

using dieselmpc::test_support::read_text;

namespace tr = dieselmpc::train;
namespace nn = dieselmpc::nn;
namespace fs = std::filesystem;

namespace {

// `dieselmpc train ...` as the command line runs it; argv[0] is "train".
int train_main(int argc, char** argv) {
  std::vector<char*> args{const_cast<char*>("dieselmpc")};
  args.insert(args.end(), argv, argv + argc);
  return dieselmpc::cli::run(argc + 1, args.data());
}

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() / ("emissionsnn_train_" + std::to_string(::getpid()) + "_" +
                                        std::to_string(reinterpret_cast<std::uintptr_t>(this) & 0xffff));
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

// Inputs uniform on [-1, 1] around an operating point, so every Mahalanobis distance of a regular
// point is at most sqrt(3 d) = 3 (for d = 3 kept inputs); a planted transient outlier sits far off.
// Column names are those of a "foreign" test cell; the mapping renames two of them.
void write_dataset(const fs::path& file, int n, bool steady, std::uint64_t seed, bool plant_outlier,
                   bool nan_row = false, const char* rail_unit = "MPa") {
  tr::Rng rng(seed, tr::RngStream::Synthetic);
  std::ofstream f(file);
  f << "# hand-made test data\n";
  f << "time,Rail_MPa,soi_main,q_pilot,N_e,NOx_ppm,soot\n";
  f << "s," << rail_unit << ",deg,mm3/stroke,rpm,ppm,%\n";
  for (int i = 0; i < n; ++i) {
    const double a = 2 * rng.uniform01() - 1, b = 2 * rng.uniform01() - 1, c = 2 * rng.uniform01() - 1;
    double p_rail = 120 + 30 * a, soi = 5 + 3 * b, N_e = 1500 + 500 * c;
    if (plant_outlier && i == n / 2) p_rail = 120 + 30 * 40;  // 40 half-ranges away
    const double pilot = steady ? 1.0 : 1.0 + 0.2 * (2 * rng.uniform01() - 1);  // constant in steady state
    const double nox = 600 + 250 * a + 120 * b * c + 60 * std::sin(2 * c) + (steady ? 0 : 5 * rng.normal());
    const double soot = 3 + 1.5 * c * c - 0.8 * a + (steady ? 0 : 0.05 * rng.normal());
    f << 0.1 * i << ',' << p_rail << ',' << soi << ',' << pilot << ',' << N_e << ',';
    if (nan_row && i == 3) f << "nan";
    else f << nox;
    f << ',' << soot << '\n';
  }
}

tr::TrainConfig small_config(const TempDir& d) {
  tr::TrainConfig cfg;
  cfg.steady_csv = d.path / "steady.csv";
  cfg.transient_csv = d.path / "transient.csv";
  cfg.out_dir = d.path / "out";
  cfg.candidates = {"p_rail", "soi_main", "q_pilot", "N_e"};
  cfg.outputs = {"NOx", "soot"};
  cfg.column_map = {{"p_rail", "Rail_MPa"}, {"NOx", "NOx_ppm"}};
  cfg.epsilon = 4.0;
  cfg.hidden = {32, 16};
  cfg.opts.epochs = 30;
  cfg.opts.lr = 0.01f;
  cfg.opts.lr_step = 15;
  cfg.verbose = false;
  cfg.input_set = tr::TrainConfig::InputSet::Selection;  // three-input data: not the EmissionsNN FMU's contract
  cfg.transient_split = tr::TrainConfig::TransientSplit::Random;  // rows independent of each other: no blocks needed
  return cfg;
}

}  // namespace

TEST(TrainPipeline, HandMadeDatasetsEndToEnd) {
  TempDir d;
  write_dataset(d.path / "steady.csv", 40, true, 1, false);
  write_dataset(d.path / "transient.csv", 201, false, 2, true);
  tr::TrainConfig cfg = small_config(d);
  std::ostringstream log;
  const tr::TrainResult r = tr::run_training(cfg, log);

  // Table 1 and the selection rule: the constant steady-state pilot quantity is dropped.
  EXPECT_EQ(r.inputs, (std::vector<std::string>{"p_rail", "soi_main", "N_e"}));
  EXPECT_EQ(r.selection.dropped, std::vector<std::string>{"q_pilot"});
  EXPECT_EQ(r.xcov.value[1][2][0], 0.0);  // steady state, q_pilot vs NOx
  EXPECT_GT(r.xcov.value[1][0][0], 0.5);  // steady state, p_rail vs NOx (NOx = 600 + 250 a + ...)
  // Mahalanobis: exactly the planted outlier goes.
  EXPECT_EQ(r.ts_removed, 1u);
  // Split on unique points per dataset, then the steady-state training points x7.
  EXPECT_EQ(r.ts_split.train, 140u);
  EXPECT_EQ(r.ts_split.val, 30u);
  EXPECT_EQ(r.ts_split.test, 30u);
  EXPECT_EQ(r.ss_split.train, 28u);
  EXPECT_EQ(r.ss_split.val, 6u);
  EXPECT_EQ(r.ss_split.test, 6u);
  EXPECT_EQ(r.train_rows, 140u + 7u * 28u);
  ASSERT_EQ(r.history.size(), 30u);
  EXPECT_LT(r.history.back().val_loss, r.history.front().val_loss);

  // The weights file: names in model terms, units from the CSV, z-score statistics, provenance.
  const nn::NetworkWeights w = nn::read_weights(r.weights);
  EXPECT_EQ(w.layer_sizes(), (std::vector<std::size_t>{3, 32, 16, 2}));
  EXPECT_EQ(w.layers.back().activation, nn::Activation::Linear);
  EXPECT_EQ(w.inputs[0].name, "p_rail");
  EXPECT_EQ(w.inputs[0].unit, "MPa");
  EXPECT_EQ(w.outputs[0].name, "NOx");
  EXPECT_EQ(w.outputs[1].unit, "%");
  EXPECT_NEAR(w.inputs[2].mean, 1500, 120);   // N_e ~ U(1000, 2000)
  EXPECT_NEAR(w.inputs[2].std, 500 / std::sqrt(3.0), 60);
  EXPECT_EQ(w.provenance_value("seed"), "1");
  EXPECT_NE(w.provenance_value("dataset_transient").find("transient.csv rows 201"), std::string::npos);
  // Each dataset's zlib CRC-32 (the file's bytes whole, as Python's zlib.crc32 of it would give), in unzip -v's form.
  for (const auto& [key, file] : {std::pair{"dataset_steady_state", "steady.csv"}, std::pair{"dataset_transient", "transient.csv"}}) {
    char hex[9];
    std::snprintf(hex, sizeof hex, "%08x", nn::crc32(read_text(d.path / file)));
    EXPECT_NE(w.provenance_value(key).find(std::string(" crc32 ") + hex), std::string::npos) << w.provenance_value(key);
  }

  // Test-split metrics from the written file: 3 subsets x 2 outputs, counts, and a useful fit.
  ASSERT_EQ(r.metrics.size(), 6u);
  EXPECT_EQ(r.metrics[0].subset, "transient");
  EXPECT_EQ(r.metrics[0].m.n, 30u);
  EXPECT_EQ(r.metrics[2].subset, "steady state");
  EXPECT_EQ(r.metrics[2].m.n, 6u);
  EXPECT_EQ(r.metrics[4].m.n, 36u);
  EXPECT_GT(r.metrics[4].m.r2, 0.5) << "NOx R2 on the test split";
  for (const auto& m : r.metrics) EXPECT_TRUE(std::isfinite(m.m.mae) && std::isfinite(m.m.rmse));
  // The report: every file present, the prediction CSV has one row per test point.
  for (const auto& p : {r.report_md, r.metrics_csv, r.history_csv, r.predictions_csv, r.xcov_csv, r.plot_svg})
    EXPECT_TRUE(fs::is_regular_file(p)) << p;
  const std::string md = read_text(r.report_md);
  EXPECT_NE(md.find("Table 1"), std::string::npos);
  EXPECT_NE(md.find("q_pilot"), std::string::npos);
  const std::string pred = read_text(r.predictions_csv);
  EXPECT_EQ(std::count(pred.begin(), pred.end(), '\n'), 1 + 36);
  const std::string svg = read_text(r.plot_svg);  // an XML declaration, then the <svg> root element
  EXPECT_EQ(svg.rfind("<?xml", 0), 0u);
  EXPECT_NE(svg.find("<svg"), std::string::npos);

  // Same seed -> the same weights file, byte for byte (no timestamps inside).
  cfg.out_dir = d.path / "out2";
  tr::run_training(cfg, log);
  EXPECT_EQ(read_text(r.weights), read_text(cfg.out_dir / "emissions_nn.weights"));
}

TEST(TrainPipeline, BlockSplitHoldsOutContiguousTransientBlocksAndLeavesTheSteadyStateSplit) {
  TempDir d;
  write_dataset(d.path / "steady.csv", 40, true, 1, false);
  write_dataset(d.path / "transient.csv", 201, false, 2, false);  // 0 ... 20 s at 10 Hz, one segment
  tr::TrainConfig random_cfg = small_config(d);
  tr::TrainConfig block_cfg = random_cfg;
  block_cfg.transient_split = tr::TrainConfig::TransientSplit::Blocks;
  block_cfg.split_block_s = 2.0;  // 20 rows; the last row joins the tenth block
  block_cfg.split_guard_s = 0.3;  // 3 rows
  std::ostringstream log;
  const tr::PreparedData a = tr::prepare_data(random_cfg, log), b = tr::prepare_data(block_cfg, log);
  EXPECT_EQ(a.test_rows_steady, b.test_rows_steady) << "the steady-state split must not depend on the transient one";
  // Test: split_sizes' 30 rows, reached with two whole blocks (40 rows, 41 with the last one); validation likewise.
  const auto whole_blocks = [](const std::vector<std::size_t>& rows) {
    std::size_t blocks = 0;
    for (std::size_t k = 0; k < rows.size(); k += rows[k] == 180 ? 21 : 20, ++blocks) {
      EXPECT_EQ(rows[k] % 20, 0u) << "a held-out block starts off the block grid at row " << rows[k];
      const std::size_t len = rows[k] == 180 ? 21 : 20;
      for (std::size_t j = 1; j < len; ++j)
        if (k + j >= rows.size() || rows[k + j] != rows[k] + j) {
          ADD_FAILURE() << "block at row " << rows[k] << " not whole";
          return blocks;
        }
    }
    return blocks;
  };
  EXPECT_EQ(whole_blocks(b.test_rows_transient), 2u);
  EXPECT_EQ(whole_blocks(b.val_rows_transient), 2u);
  const std::size_t held_rows = b.test_rows_transient.size() + b.val_rows_transient.size();
  // No training row within 3 rows of a held-out one; what the guard left out is counted.
  std::vector<std::size_t> held = b.test_rows_transient;
  held.insert(held.end(), b.val_rows_transient.begin(), b.val_rows_transient.end());
  for (std::size_t r : b.train_rows_transient)
    for (std::size_t h : held) EXPECT_GE(r > h ? r - h : h - r, 3u) << "training row " << r << ", held-out row " << h;
  EXPECT_EQ(b.train_rows_transient.size() + held_rows + std::stoul(b.res.ts_split_text.substr(b.res.ts_split_text.rfind(' ') + 1)),
            201u);
  EXPECT_EQ(a.res.ts_split_text, "random rows");

  // The weights file records the split, and the evaluation re-derives it from there.
  block_cfg.opts.epochs = 1;
  const tr::TrainResult r = tr::run_training(block_cfg, log);
  const nn::NetworkWeights w = nn::read_weights(r.weights);
  EXPECT_NE(w.provenance_value("split").find("transient split blocks of 2 s (20 rows, 10 blocks"), std::string::npos)
      << w.provenance_value("split");
  tr::TrainConfig again = small_config(d);
  tr::use_recorded_split(w, again);
  EXPECT_EQ(again.transient_split, tr::TrainConfig::TransientSplit::Blocks);
  EXPECT_EQ(again.split_block_s, 2.0);
  EXPECT_EQ(again.split_guard_s, 0.3);
  EXPECT_EQ(tr::prepare_data(again, log).test_rows_transient, b.test_rows_transient);
  // The split's seed is the weights' too, whatever the command line gave.
  again.opts.seed = block_cfg.opts.seed + 41;
  tr::use_recorded_split(w, again);
  EXPECT_EQ(again.opts.seed, block_cfg.opts.seed);
  EXPECT_EQ(tr::prepare_data(again, log).test_rows_transient, b.test_rows_transient);
  {
    nn::NetworkWeights bad = w;
    for (auto& [key, value] : bad.provenance)
      if (key == "seed") value = "seven";
    EXPECT_THROW(tr::use_recorded_split(bad, again), std::runtime_error);
  }
  nn::NetworkWeights old = w;  // a file from before session 10: no split mode named
  for (auto& [key, value] : old.provenance)
    if (key == "split") value = value.substr(0, value.find(';'));
  tr::use_recorded_split(old, again);
  EXPECT_EQ(again.transient_split, tr::TrainConfig::TransientSplit::Random);

  // Too short for its blocks: refused with the fix named.
  block_cfg.split_block_s = 15.0;
  try {
    (void)tr::prepare_data(block_cfg, log);
    ADD_FAILURE() << "one block cannot fill three subsets";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("--split-block"), std::string::npos) << e.what();
  }
}

TEST(TrainPipeline, EpsilonZeroKeepsEveryTransientRowAndALargerEpsilonRemovesNoMore) {
  // The planted point sits 40 half-ranges off in p_rail: its Mahalanobis distance to the steady state is about
  // 40 sqrt(3) = 69 (p_rail's sd is 1/sqrt(3) half-ranges), every regular point's at most sqrt(3 * 3) = 3.
  TempDir d;
  write_dataset(d.path / "steady.csv", 40, true, 1, false);
  write_dataset(d.path / "transient.csv", 201, false, 2, true);
  tr::TrainConfig cfg = small_config(d);
  std::ostringstream log;
  const auto removed = [&](std::optional<double> eps) {
    cfg.epsilon = eps;
    const tr::PreparedData p = tr::prepare_data(cfg, log);
    EXPECT_EQ(p.res.ts_split.train + p.res.ts_split.val + p.res.ts_split.test + p.res.ts_removed, 201u);
    return p.res.ts_removed;
  };
  EXPECT_EQ(removed(0.0), 0u) << "--epsilon 0 switches the removal off";
  EXPECT_EQ(removed(4.0), 1u);
  EXPECT_EQ(removed(30.0), 1u);
  EXPECT_EQ(removed(200.0), 0u) << "the planted point lies within 200";
  EXPECT_GE(removed(2.0), 1u);
  EXPECT_GE(removed(1.0), removed(2.0)) << "a smaller epsilon removes at least as many";
  EXPECT_EQ(removed(std::nullopt), 1u) << "the default sqrt(chi2_3^-1(0.999)) = 4.03";
}

// The evaluation re-derives the training rows with the weights' own outlier removal (`train --evaluate` without
// --epsilon): the planted point removed in training is removed again, whatever the evaluating config's epsilon.
TEST(TrainPipeline, RecordedOutlierRemovalIsTheTrainingsOwn) {
  TempDir d;
  write_dataset(d.path / "steady.csv", 40, true, 1, false);
  write_dataset(d.path / "transient.csv", 201, false, 2, true);
  tr::TrainConfig cfg = small_config(d);
  cfg.epsilon = 30.0;
  cfg.opts.epochs = 1;
  std::ostringstream log;
  const nn::NetworkWeights w = nn::read_weights(tr::run_training(cfg, log).weights);
  EXPECT_EQ(w.provenance_value("outliers"), "mahalanobis epsilon 30 removed 1");
  tr::TrainConfig again = small_config(d);
  again.epsilon = 0.0;  // would keep the planted point
  tr::use_recorded_outlier_removal(w, again);
  ASSERT_TRUE(again.epsilon.has_value());
  EXPECT_EQ(*again.epsilon, 30.0);
  EXPECT_EQ(tr::prepare_data(again, log).res.ts_removed, 1u);

  nn::NetworkWeights old = w;  // a file without the line: the config's own stays
  std::erase_if(old.provenance, [](const auto& kv) { return kv.first == "outliers"; });
  again.epsilon = 0.0;
  tr::use_recorded_outlier_removal(old, again);
  EXPECT_EQ(*again.epsilon, 0.0);
  for (const char* bad : {"mahalanobis epsilon -1 removed 0", "mahalanobis epsilon nan removed 0", "epsilon 3",
                          "mahalanobis epsilon 3x removed 0", "mahalanobis epsilon 3 removed 0 more"}) {
    nn::NetworkWeights b = w;
    for (auto& [key, value] : b.provenance)
      if (key == "outliers") value = bad;
    try {
      tr::use_recorded_outlier_removal(b, again);
      ADD_FAILURE() << "accepted the outliers line '" << bad << "'";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
    }
  }
}

TEST(TrainPipeline, DataErrorsNameFileColumnAndRow) {
  TempDir d;
  write_dataset(d.path / "steady.csv", 40, true, 1, false);
  write_dataset(d.path / "transient.csv", 50, false, 2, false, /*nan_row=*/true);
  tr::TrainConfig cfg = small_config(d);
  std::ostringstream log;
  try {
    tr::run_training(cfg, log);
    FAIL();
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("transient.csv"), std::string::npos) << m;
    EXPECT_NE(m.find("column 'NOx_ppm', data row 4: value is NaN"), std::string::npos) << m;
  }
  cfg.column_map.push_back({"p_rial", "Rail_MPa"});  // a typo in the mapping is not silently ignored
  try {
    tr::run_training(cfg, log);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("--map names 'p_rial'"), std::string::npos) << e.what();
  }
  cfg.column_map.clear();  // "Rail_MPa" is not called p_rail
  try {
    tr::run_training(cfg, log);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no column 'p_rail'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("--map p_rail=COLUMN"), std::string::npos) << e.what();
  }
}

TEST(TrainPipeline, UnitsThatDifferBetweenDatasetsAreAnError) {
  TempDir d;
  write_dataset(d.path / "steady.csv", 40, true, 1, false);
  write_dataset(d.path / "transient.csv", 50, false, 2, false, false, "bar");
  std::ostringstream log;
  try {
    tr::run_training(small_config(d), log);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("'p_rail' is in [MPa]"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("but in [bar]"), std::string::npos) << e.what();
  }
}

TEST(TrainPipeline, ZeroEpochsStillWritesAnUntrainedModelAndReport) {
  TempDir d;
  write_dataset(d.path / "steady.csv", 40, true, 1, false);
  write_dataset(d.path / "transient.csv", 60, false, 2, false);
  tr::TrainConfig cfg = small_config(d);
  cfg.opts.epochs = 0;
  std::ostringstream log;
  const tr::TrainResult r = tr::run_training(cfg, log);
  EXPECT_TRUE(r.history.empty());
  EXPECT_NO_THROW(nn::MlpInference::from_file(r.weights));
  EXPECT_TRUE(fs::is_regular_file(r.report_md));
}

TEST(TrainMain, HelpUsageAndFailures) {
  {
    char a0[] = "train", a1[] = "--help";
    char* argv[] = {a0, a1};
    testing::internal::CaptureStdout();
    EXPECT_EQ(train_main(2, argv), 0);
    EXPECT_NE(testing::internal::GetCapturedStdout().find("usage: dieselmpc train"), std::string::npos);
  }
  {
    char a0[] = "train", a1[] = "--bogus";
    char* argv[] = {a0, a1};
    testing::internal::CaptureStderr();
    EXPECT_EQ(train_main(2, argv), 2);
    EXPECT_NE(testing::internal::GetCapturedStderr().find("unknown option '--bogus'"), std::string::npos);
  }
  {
    char a0[] = "train", a1[] = "--steady-state", a2[] = "/nonexistent/s.csv", a3[] = "--transient", a4[] = "/nonexistent/t.csv";
    char* argv[] = {a0, a1, a2, a3, a4};
    testing::internal::CaptureStderr();
    EXPECT_EQ(train_main(5, argv), 1);
    EXPECT_NE(testing::internal::GetCapturedStderr().find("/nonexistent/s.csv"), std::string::npos);
  }
  {
    char a0[] = "train", a1[] = "--epochs", a2[] = "ten";
    char* argv[] = {a0, a1, a2};
    testing::internal::CaptureStderr();
    EXPECT_EQ(train_main(3, argv), 2);
    EXPECT_NE(testing::internal::GetCapturedStderr().find("'ten' is not a valid number"), std::string::npos);
  }
}

TEST(TrainMain, RunsTheProcedureFromTheCommandLine) {
  TempDir d;
  write_dataset(d.path / "steady.csv", 40, true, 1, false);
  write_dataset(d.path / "transient.csv", 101, false, 2, false);
  const std::string s = (d.path / "steady.csv").string(), t = (d.path / "transient.csv").string(),
                    o = (d.path / "cli").string();
  std::vector<std::string> args = {"train", "--steady-state", s, "--transient", t, "--out", o,
                                   "--candidates", "p_rail,soi_main,q_pilot,N_e", "--map", "p_rail=Rail_MPa,NOx=NOx_ppm",
                                   "--input-set", "selection", "--hidden=16,8", "--epochs", "3", "--lr", "1e-3", "--seed", "5", "--quiet",
                                   "--transient-split", "blocks", "--split-block", "1", "--split-guard", "0.2"};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  testing::internal::CaptureStdout();
  EXPECT_EQ(train_main(static_cast<int>(argv.size()), argv.data()), 0);
  const std::string out = testing::internal::GetCapturedStdout();
  EXPECT_NE(out.find("dropped by |r| < 0.05: q_pilot"), std::string::npos) << out;
  const nn::NetworkWeights w = nn::read_weights(fs::path(o) / "emissions_nn.weights");
  EXPECT_EQ(w.layer_sizes(), (std::vector<std::size_t>{3, 16, 8, 2}));
  EXPECT_EQ(w.provenance_value("seed"), "5");
  EXPECT_NE(w.provenance_value("command").find("--hidden=16,8"), std::string::npos);
  // The block-wise transient split (10 s of data, blocks of 1 s), and the file says so.
  EXPECT_NE(w.provenance_value("split").find("transient split blocks of 1 s (10 rows"), std::string::npos)
      << w.provenance_value("split");
}

TEST(TrainMain, EvaluateRefusesDataWhoseAnalyserLagIsNotTheWeights) {
  // A network trained through the analysers' lag is evaluated through the filters its weights record; a transient
  // file whose header states other instruments is refused, naming both, instead of scored through the wrong lag.
  TempDir d;
  write_dataset(d.path / "steady.csv", 40, true, 1, false);
  write_dataset(d.path / "plain.csv", 201, false, 2, false);
  const auto with_sensors = [&](const fs::path& out, const char* nox_lag) {
    std::ofstream f(out);
    f << "# sensor NOx [ppm]: CLD (cell.NOx); delay 0.2 s, lag " << nox_lag << " s, noise sd 3 ppm + 1 % of reading\n"
      << "# sensor soot [%]: opacimeter (cell.soot); delay 0.15 s, lag 0.1 s, noise sd 0.1 % + 1 % of reading\n"
      << read_text(d.path / "plain.csv");
  };
  with_sensors(d.path / "transient.csv", "0.35");
  with_sensors(d.path / "other_cell.csv", "0.8");
  const std::string s = (d.path / "steady.csv").string(), o = (d.path / "lag").string();
  auto run = [&](const fs::path& transient, std::vector<std::string> extra) {
    std::vector<std::string> args = {"train", "--steady-state", s, "--transient", transient.string(), "--out", o,
                                     "--candidates", "p_rail,soi_main,q_pilot,N_e", "--map", "p_rail=Rail_MPa,NOx=NOx_ppm",
                                     "--input-set", "selection", "--hidden=8", "--epochs", "1", "--transient-split", "blocks", "--split-block", "1",
                                     "--quiet"};
    args.insert(args.end(), extra.begin(), extra.end());
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    testing::internal::CaptureStdout();
    testing::internal::CaptureStderr();
    const int rc = train_main(static_cast<int>(argv.size()), argv.data());
    (void)testing::internal::GetCapturedStdout();
    return std::make_pair(rc, testing::internal::GetCapturedStderr());
  };
  ASSERT_EQ(run(d.path / "transient.csv", {"--analyser-lag"}).first, 0);
  EXPECT_EQ(run(d.path / "transient.csv", {"--evaluate"}).first, 0) << "the same instruments evaluate";
  const auto [rc, err] = run(d.path / "other_cell.csv", {"--evaluate"});
  EXPECT_EQ(rc, 1);
  EXPECT_NE(err.find("was trained through the analysers' lag 'NOx delay 0.2 s lag 0.35 s"), std::string::npos) << err;
  EXPECT_NE(err.find("NOx delay 0.2 s lag 0.8 s"), std::string::npos) << err;
}

// `train` on the small three-input cell of `dir` (steady.csv, transient.csv; 8 hidden units, 1 epoch) into dir/out_name,
// with `extra` options: the exit status and what it printed on stdout.
namespace {
std::pair<int, std::string> small_train_cli(const fs::path& dir, const std::string& out_name, std::vector<std::string> extra) {
  std::vector<std::string> args = {"train", "--steady-state", (dir / "steady.csv").string(), "--transient",
                                   (dir / "transient.csv").string(), "--out", (dir / out_name).string(),
                                   "--candidates", "p_rail,soi_main,q_pilot,N_e", "--map", "p_rail=Rail_MPa,NOx=NOx_ppm",
                                   "--input-set", "selection", "--hidden=8", "--epochs", "1"};
  args.insert(args.end(), extra.begin(), extra.end());
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  testing::internal::CaptureStdout();
  const int rc = train_main(static_cast<int>(argv.size()), argv.data());
  return {rc, testing::internal::GetCapturedStdout()};
}
}  // namespace

TEST(TrainMain, EvaluateTakesTheTransientSplitFromTheCommandLineWhenGiven) {
  // A screen of candidate data for a block-split retrain, with an existing (random-split) network's normalisation:
  // without --transient-split the evaluation re-derives the weights' recorded random split; with it, the blocks asked
  // for (so a screen needs no edited copy of the weights header).
  TempDir d;
  write_dataset(d.path / "steady.csv", 40, true, 1, false);
  write_dataset(d.path / "transient.csv", 201, false, 2, false);
  auto run = [&](std::vector<std::string> extra) { return small_train_cli(d.path, "screen", std::move(extra)); };
  ASSERT_EQ(run({}).first, 0);  // trained with the default random split
  const auto recorded = run({"--evaluate"});
  ASSERT_EQ(recorded.first, 0);
  EXPECT_NE(recorded.second.find("train: split transient (random rows"), std::string::npos) << recorded.second;
  EXPECT_EQ(recorded.second.find("command line's (--transient-split)"), std::string::npos) << recorded.second;
  const auto asked = run({"--evaluate", "--transient-split", "blocks", "--split-block", "1", "--split-guard", "0.2"});
  ASSERT_EQ(asked.first, 0);
  EXPECT_NE(asked.second.find("train: split transient (blocks of 1 s (10 rows"), std::string::npos) << asked.second;
  EXPECT_NE(asked.second.find("command line's (--transient-split)"), std::string::npos) << asked.second;
  EXPECT_NE(asked.second.find("is not the one"), std::string::npos) << "the split differs from the recorded one: warned";
}

TEST(TrainMain, EvaluateTakesTheOutlierRemovalFromTheWeightsUnlessTheCommandLineGivesOne) {
  // Trained with the removal off (--epsilon 0, as the shipped network): the evaluation's training rows keep the planted
  // point without being told, where the default epsilon (4.03 here) would remove it and re-derive another split.
  TempDir d;
  write_dataset(d.path / "steady.csv", 40, true, 1, false);
  write_dataset(d.path / "transient.csv", 201, false, 2, true);
  auto run = [&](std::vector<std::string> extra) { return small_train_cli(d.path, "out", std::move(extra)); };
  ASSERT_EQ(run({"--epsilon", "0"}).first, 0);
  const auto recorded = run({"--evaluate"});
  ASSERT_EQ(recorded.first, 0);
  EXPECT_NE(recorded.second.find("Mahalanobis epsilon 0 removed 0 of 201"), std::string::npos) << recorded.second;
  EXPECT_NE(recorded.second.find("outlier removal as"), std::string::npos) << "the log says where epsilon came from";
  EXPECT_EQ(recorded.second.find("is not the one"), std::string::npos) << recorded.second;
  const auto asked = run({"--evaluate", "--epsilon", "30"});
  ASSERT_EQ(asked.first, 0);
  EXPECT_NE(asked.second.find("Mahalanobis epsilon 30 removed 1 of 201"), std::string::npos) << asked.second;
  EXPECT_EQ(asked.second.find("outlier removal as"), std::string::npos) << asked.second;
  EXPECT_NE(asked.second.find("is not the one"), std::string::npos) << "other training rows than the weights': warned";
  // --outlier-quantile asks for the default epsilon of another quantile: the command line's removal too.
  const auto quantile = run({"--evaluate", "--outlier-quantile", "0.999"});
  ASSERT_EQ(quantile.first, 0);
  EXPECT_NE(quantile.second.find("removed 1 of 201"), std::string::npos) << quantile.second;
  EXPECT_EQ(quantile.second.find("outlier removal as"), std::string::npos) << quantile.second;
}

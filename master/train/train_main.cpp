#include "train/train_main.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <exception>
#include <iostream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include <fstream>
#include <sstream>

#include "dieselmpc/csv/csv_table.hpp"
#include "emissionsnn/mlp_inference.hpp"
#include "train/coverage.hpp"
#include "train/train_pipeline.hpp"

namespace dieselmpc::train {
namespace {

constexpr const char* kUsage = R"(usage: dieselmpc train --steady-state FILE --transient FILE [options]

Trains the EmissionsNN with the procedure of the paper (Sec. 2.1): normalised cross-covariance table
(Table 1), input selection, Mahalanobis outlier removal of transient points against the steady-state
set, 70/15/15 split, steady-state training points repeated 7x, z-score normalisation, MLP with ReLU,
MSE loss, SGD with momentum and StepLR. Writes the weights file and a report (Markdown, CSV, SVG).

data:
  --steady-state FILE     steady-state dataset (CSV, header row of names, unit row or .units sidecar)
  --transient FILE        transient dataset (same columns)
  --candidates A,B,...    candidate inputs, model names [p_rail,soi_main,q_main,q_pilot,M_e,N_e,p_im,
                          p_em,maf,u_egr,u_vgt]
  --outputs A,B,...       outputs [NOx,soot]
  --map NAME=COLUMN       read model name NAME from CSV column COLUMN (repeatable, or comma list)
  --inputs A,B,...        use exactly these inputs (skips the selection rule; table still reported)
  --xcov-threshold T      keep a candidate if in every dataset max |r| over outputs >= T [0.05]
  --epsilon E             Mahalanobis threshold; 0 disables the removal [sqrt(chi2 quantile)]
  --outlier-quantile P    chi-square quantile for the default epsilon [0.999]
  --ss-repeat K           steady-state training points repeated K times [7]
  --split TRAIN,VAL       fractions of unique points (test = rest) [0.70,0.15]
network and optimiser:
  --hidden A,B,...        hidden layer sizes [1024,512,32]
  --output-activation X   linear | relu (the output layer; see docs/emissionsnn.md) [linear]
  --epochs N [1000]  --batch N [40]  --lr X [1e-4]  --momentum X [0.9]
  --lr-step N [1000]  --lr-gamma X [0.5]  --seed N [1]
  --paper-lr-schedule     the paper's StepLR (lr halved every 100 epochs; same as --lr-step 100). The default
                          keeps lr 1e-4 for the 1000 epochs: about half the test error (docs/emissionsnn.md)
output:
  --out DIR               report folder [train-out]
  --weights FILE          weights file [DIR/emissions_nn.weights]
evaluation of a trained model (no training; the same data options as its training, docs/emissionsnn.md):
  --evaluate              re-derive the test split of the weights file and write into --out's report.md
                          the test error against the noise-free truth (the datasets' *_truth.csv of
                          `dieselmpc dyno --truth`, when present) and, with --coverage-of, the coverage
  --truth-steady FILE     noise-free steady-state dataset [<steady-state>_truth.csv]
  --truth-transient FILE  noise-free transient dataset [<transient>_truth.csv]
  --coverage-of DIR       how much of the closed-loop runs in DIR (*.csv, e.g. the study's out/runs) lies
                          inside the training data (implies --evaluate; also writes coverage.md)
  --coverage-map IN=COL   read network input IN from run-file column COL (repeatable, or comma list); the
                          others from C.IN with C = --coverage-component [nn]. The shipped closed loop feeds
                          the network from the plant: p_rail=plant.p_rail, ..., N_e=plant.N_e_used,
                          u_egr=plant.u_egr_eff, u_vgt=plant.u_vgt_eff (docs/emissionsnn.md)
  --coverage-component C  the component prefix of unmapped inputs' columns [nn]
  --quiet                 no per-epoch progress
  --help                  this text
)";

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

std::vector<std::string> split_list(std::string_view s) {
  std::vector<std::string> out;
  std::size_t i = 0;
  while (i <= s.size()) {
    const std::size_t j = std::min(s.find(',', i), s.size());
    std::string item(s.substr(i, j - i));
    if (item.empty()) throw UsageError("empty item in list '" + std::string(s) + "'");
    out.push_back(item);
    i = j + 1;
  }
  return out;
}

template <class T>
T parse_num(std::string_view opt, std::string_view v) {
  T x{};
  auto [p, ec] = std::from_chars(v.data(), v.data() + v.size(), x);
  if (ec != std::errc() || p != v.data() + v.size()) throw UsageError(std::string(opt) + ": '" + std::string(v) + "' is not a valid number");
  if constexpr (std::is_floating_point_v<T>)
    if (!std::isfinite(x)) throw UsageError(std::string(opt) + ": value must be finite");
  return x;
}

std::filesystem::path coverage_of, truth_steady, truth_transient;
std::string coverage_component = "nn";
std::vector<std::pair<std::string, std::string>> coverage_map;
bool evaluate_only = false;

std::filesystem::path truth_beside(const std::filesystem::path& dataset) {
  return dataset.parent_path() / (dataset.stem().string() + "_truth" + dataset.extension().string());
}

// Replaces the report section starting with `title` (up to the next "## " heading) or appends it.
void put_report_section(const std::filesystem::path& report, const std::string& title, const std::string& md) {
  std::string text;
  if (std::ifstream f(report); f) {
    std::stringstream ss;
    ss << f.rdbuf();
    text = ss.str();
  }
  const std::size_t at = text.find(title);
  if (at != std::string::npos) {
    const std::size_t next = text.find("\n## ", at + 1);
    text.erase(at, next == std::string::npos ? std::string::npos : next + 1 - at);
  }
  while (!text.empty() && text.back() == '\n') text.pop_back();
  text += (text.empty() ? "" : "\n\n") + md;
  if (text.back() != '\n') text += '\n';
  std::ofstream(report) << text;
}

// The test split's error against the noise-free truth: predictions from the measured inputs, compared with
// the outputs before the instruments (no noise, no analyser delay or lag) of the same rows.
std::string truth_section(const TrainConfig& cfg, const PreparedData& d, nn::MlpInference& inf,
                          const std::filesystem::path& ts_truth, const std::filesystem::path& ss_truth) {
  const csv::Table tt = csv::read_csv(ts_truth), st = csv::read_csv(ss_truth);
  std::vector<MetricsRow> rows;
  std::vector<double> x(inf.input_count()), y(cfg.outputs.size());
  for (int sub = 0; sub < 2; ++sub) {
    const csv::Table& truth = sub == 0 ? tt : st;
    const auto& file_rows = sub == 0 ? d.test_rows_transient : d.test_rows_steady;
    const Eigen::Index col0 = sub == 0 ? 0 : static_cast<Eigen::Index>(d.n_test_transient);
    for (std::size_t o = 0; o < cfg.outputs.size(); ++o) {
      const std::string& name = cfg.outputs[o];
      if (!truth.find(name)) throw std::runtime_error(truth.source + ": no column '" + name + "'");
      std::vector<double> meas, pred;
      for (std::size_t k = 0; k < file_rows.size(); ++k) {
        if (file_rows[k] >= truth.rows())
          throw std::runtime_error(truth.source + ": fewer rows than the dataset (row " + std::to_string(file_rows[k]) + ")");
        const Eigen::Index c = col0 + static_cast<Eigen::Index>(k);
        for (std::size_t i = 0; i < x.size(); ++i) x[i] = d.Xte(static_cast<Eigen::Index>(i), c);
        inf.predict(x, y);
        meas.push_back(truth.column(name)[file_rows[k]]);
        pred.push_back(y[o]);
      }
      rows.push_back({sub == 0 ? "transient" : "steady state", name, truth.unit(name), error_metrics(meas, pred)});
    }
  }
  return "## Test error against the noise-free truth\n\nThe same test rows, predicted from their measured inputs, "
         "against the outputs before the instruments (`" + ts_truth.generic_string() + "`, `" + ss_truth.generic_string() +
         "`: no noise, no analyser delay or lag; the steady-state truth is the mean over the averaging window).\n\n" +
         metrics_markdown(rows);
}

// The evaluation mode: the test error against the truth and the closed-loop coverage of a trained model.
void run_evaluation(const TrainConfig& cfg, std::ostream& log) {
  PreparedData prepared = prepare_data(cfg, log);
  const std::filesystem::path weights = cfg.weights.empty() ? cfg.out_dir / "emissions_nn.weights" : cfg.weights;
  const nn::NetworkWeights w = nn::read_weights(weights);
  const TrainResult& res = prepared.res;
  const std::filesystem::path report = cfg.out_dir / "report.md";
  const std::filesystem::path ts_truth = truth_transient.empty() ? truth_beside(cfg.transient_csv) : truth_transient;
  const std::filesystem::path ss_truth = truth_steady.empty() ? truth_beside(cfg.steady_csv) : truth_steady;
  if (std::filesystem::exists(ts_truth) && std::filesystem::exists(ss_truth)) {
    nn::MlpInference inf = nn::MlpInference::from_file(weights);
    const std::string md = truth_section(cfg, prepared, inf, ts_truth, ss_truth);
    put_report_section(report, "## Test error against the noise-free truth", md + "\n(`" + cfg.command_line + "`)\n");
    log << md << '\n';
  } else {
    log << "train: no truth datasets (" << ts_truth.string() << ", " << ss_truth.string() << "): no error against the truth\n";
  }
  if (coverage_of.empty()) return;
  std::vector<std::string> names;
  std::vector<double> mean, sd;
  for (const auto& s : w.inputs) {
    names.push_back(s.name);
    mean.push_back(s.mean);
    sd.push_back(s.std);
  }
  if (names != res.inputs)
    throw std::runtime_error(weights.string() + ": its inputs are not those the data options select (train it with "
                             "the same options, or pass the same --inputs)");
  const Eigen::Index n_ts = static_cast<Eigen::Index>(res.ts_split.train), n_ss = static_cast<Eigen::Index>(res.ss_split.train);
  Eigen::MatrixXd ref(prepared.Xtr.rows(), n_ts + n_ss);
  ref << prepared.Xtr.leftCols(n_ts), prepared.Xtr.middleCols(n_ts, n_ss);  // the steady-state repeats once
  std::vector<std::string> columns;
  for (const auto& n : names) {
    std::string c = coverage_component + "." + n;
    for (const auto& [in, col] : coverage_map)
      if (in == n) c = col;
    columns.push_back(c);
  }
  for (const auto& [in, col] : coverage_map)
    if (std::find(names.begin(), names.end(), in) == names.end())
      throw std::runtime_error("--coverage-map: '" + in + "' is not an input of " + weights.string());
  const CoverageReport rep = closed_loop_coverage(names, ref, mean, sd, coverage_of, columns);
  const std::string md = coverage_markdown(rep, "the run files in `" + coverage_of.generic_string() + "`");
  std::filesystem::create_directories(cfg.out_dir);
  std::ofstream(cfg.out_dir / "coverage.md") << "<!-- " << cfg.command_line << " -->\n" << md;
  put_report_section(report, "## Closed-loop coverage", md + "\n(`" + cfg.command_line + "`)\n");
  log << "train: coverage " << rep.covered() << " of " << rep.samples() << " closed-loop samples ("
      << 100.0 * rep.share() << " %), threshold " << rep.threshold << " (z-space); wrote " << (cfg.out_dir / "coverage.md").string()
      << " and " << report.string() << '\n';
}

TrainConfig parse_args(int argc, char** argv, bool& help) {
  TrainConfig cfg;
  cfg.opts.lr_step = 1000;  // the CLI's default (the library's TrainOptions keep the paper's 100)
  coverage_of.clear(), truth_steady.clear(), truth_transient.clear();  // one command per call
  coverage_component = "nn";
  coverage_map.clear();
  evaluate_only = false;
  std::string cmd = "dieselmpc";
  for (int i = 0; i < argc; ++i) cmd += std::string(" ") + argv[i];
  cfg.command_line = cmd;
  for (int i = 1; i < argc; ++i) {
    std::string arg = argv[i];
    std::string value;
    bool has_value = false;
    if (const auto eq = arg.find('='); arg.starts_with("--") && eq != std::string::npos) {
      value = arg.substr(eq + 1);
      arg = arg.substr(0, eq);
      has_value = true;
    }
    auto need = [&]() -> std::string {
      if (has_value) return value;
      if (i + 1 >= argc) throw UsageError(arg + " needs a value");
      return argv[++i];
    };
    if (arg == "--help" || arg == "-h") {
      help = true;
      return cfg;
    } else if (arg == "--quiet") {
      cfg.verbose = false;
    } else if (arg == "--steady-state") {
      cfg.steady_csv = need();
    } else if (arg == "--transient") {
      cfg.transient_csv = need();
    } else if (arg == "--candidates") {
      cfg.candidates = split_list(need());
    } else if (arg == "--outputs") {
      cfg.outputs = split_list(need());
    } else if (arg == "--inputs") {
      cfg.forced_inputs = split_list(need());
    } else if (arg == "--map") {
      for (const auto& m : split_list(need())) {
        const auto eq = m.find('=');
        if (eq == std::string::npos || eq == 0 || eq + 1 == m.size()) throw UsageError("--map: expected NAME=COLUMN, got '" + m + "'");
        cfg.column_map.emplace_back(m.substr(0, eq), m.substr(eq + 1));
      }
    } else if (arg == "--xcov-threshold") {
      cfg.xcov_threshold = parse_num<double>(arg, need());
    } else if (arg == "--epsilon") {
      cfg.epsilon = parse_num<double>(arg, need());
      if (*cfg.epsilon < 0) throw UsageError("--epsilon must be >= 0");
    } else if (arg == "--outlier-quantile") {
      cfg.outlier_quantile = parse_num<double>(arg, need());
      if (!(cfg.outlier_quantile > 0 && cfg.outlier_quantile < 1)) throw UsageError("--outlier-quantile must be in (0, 1)");
    } else if (arg == "--ss-repeat") {
      cfg.ss_repeat = parse_num<std::size_t>(arg, need());
      if (cfg.ss_repeat == 0) throw UsageError("--ss-repeat must be >= 1");
    } else if (arg == "--split") {
      const auto f = split_list(need());
      if (f.size() != 2) throw UsageError("--split: expected TRAIN,VAL (test is the rest)");
      cfg.f_train = parse_num<double>(arg, f[0]);
      cfg.f_val = parse_num<double>(arg, f[1]);
      if (cfg.f_train <= 0 || cfg.f_val < 0 || cfg.f_train + cfg.f_val > 1.0 + 1e-12)
        throw UsageError("--split: fractions must be > 0 and sum to at most 1");
    } else if (arg == "--hidden") {
      cfg.hidden.clear();
      for (const auto& h : split_list(need())) {
        cfg.hidden.push_back(parse_num<std::size_t>(arg, h));
        if (cfg.hidden.back() == 0) throw UsageError("--hidden: sizes must be positive");
      }
    } else if (arg == "--output-activation") {
      const std::string v = need();
      if (v == "linear") cfg.output_activation = Activation::Linear;
      else if (v == "relu") cfg.output_activation = Activation::Relu;
      else throw UsageError("--output-activation: expected linear or relu, got '" + v + "'");
    } else if (arg == "--epochs") {
      cfg.opts.epochs = parse_num<std::size_t>(arg, need());
    } else if (arg == "--batch") {
      cfg.opts.batch = parse_num<std::size_t>(arg, need());
      if (cfg.opts.batch == 0) throw UsageError("--batch must be >= 1");
    } else if (arg == "--lr") {
      cfg.opts.lr = parse_num<float>(arg, need());
      if (!(cfg.opts.lr > 0)) throw UsageError("--lr must be > 0");
    } else if (arg == "--momentum") {
      cfg.opts.momentum = parse_num<float>(arg, need());
      if (cfg.opts.momentum < 0 || cfg.opts.momentum >= 1) throw UsageError("--momentum must be in [0, 1)");
    } else if (arg == "--paper-lr-schedule") {
      cfg.opts.lr_step = 100;
      cfg.opts.lr_gamma = 0.5f;
    } else if (arg == "--lr-step") {
      cfg.opts.lr_step = parse_num<std::size_t>(arg, need());
    } else if (arg == "--lr-gamma") {
      cfg.opts.lr_gamma = parse_num<float>(arg, need());
      if (!(cfg.opts.lr_gamma > 0)) throw UsageError("--lr-gamma must be > 0");
    } else if (arg == "--seed") {
      cfg.opts.seed = parse_num<std::uint64_t>(arg, need());
    } else if (arg == "--out") {
      cfg.out_dir = need();
    } else if (arg == "--weights") {
      cfg.weights = need();
    } else if (arg == "--coverage-of") {
      coverage_of = need();
      evaluate_only = true;
    } else if (arg == "--evaluate") {
      evaluate_only = true;
    } else if (arg == "--truth-steady") {
      truth_steady = need();
    } else if (arg == "--truth-transient") {
      truth_transient = need();
    } else if (arg == "--coverage-component") {
      coverage_component = need();
    } else if (arg == "--coverage-map") {
      std::string list = need();
      std::size_t at = 0;
      while (at <= list.size()) {
        const std::size_t comma = std::min(list.find(',', at), list.size());
        const std::string m = list.substr(at, comma - at);
        const auto eq = m.find('=');
        if (eq == std::string::npos || eq == 0 || eq + 1 == m.size())
          throw UsageError("--coverage-map: expected IN=COLUMN, got '" + m + "'");
        coverage_map.emplace_back(m.substr(0, eq), m.substr(eq + 1));
        at = comma + 1;
      }
    } else {
      throw UsageError("unknown option '" + arg + "'");
    }
  }
  if (cfg.steady_csv.empty() || cfg.transient_csv.empty())
    throw UsageError("--steady-state and --transient are required");
  return cfg;
}

}  // namespace

int train_main(int argc, char** argv) {
  bool help = false;
  TrainConfig cfg;
  try {
    cfg = parse_args(argc, argv, help);
  } catch (const UsageError& e) {
    std::cerr << "dieselmpc train: " << e.what() << "\n(see dieselmpc train --help)\n";
    return 2;
  }
  if (help) {
    std::cout << kUsage;
    return 0;
  }
  try {
    if (evaluate_only)
      run_evaluation(cfg, std::cout);
    else
      run_training(cfg, std::cout);
  } catch (const std::exception& e) {
    std::cerr << "dieselmpc train: error: " << e.what() << '\n';
    return 1;
  }
  return 0;
}

}  // namespace dieselmpc::train

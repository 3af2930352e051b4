#include "train/train_main.hpp"

#include <charconv>
#include <cmath>
#include <exception>
#include <iostream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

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
  --lr-step N [100]  --lr-gamma X [0.5]  --seed N [1]
output:
  --out DIR               report folder [train-out]
  --weights FILE          weights file [DIR/emissions_nn.weights]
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

TrainConfig parse_args(int argc, char** argv, bool& help) {
  TrainConfig cfg;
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
    run_training(cfg, std::cout);
  } catch (const std::exception& e) {
    std::cerr << "dieselmpc train: error: " << e.what() << '\n';
    return 1;
  }
  return 0;
}

}  // namespace dieselmpc::train

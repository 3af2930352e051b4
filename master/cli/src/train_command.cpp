// `dieselmpc train` on the command table: master/train/include/dieselmpc/train/command.hpp.
#include <cstdint>

#include "command_line.hpp"
#include "dieselmpc/train/command.hpp"

namespace dieselmpc::cli {

namespace {
const char* kUsage = R"(usage: dieselmpc train --steady-state FILE --transient FILE [options]

Trains the EmissionsNN with the procedure of the paper (Sec. 2.1): normalised cross-covariance table
(Table 1), input selection, Mahalanobis outlier removal of transient points against the steady-state
set, 70/15/15 split, steady-state training points repeated 7x, z-score normalisation, MLP with ReLU,
MSE loss, StepLR; the optimiser is Adam (the paper's SGD with momentum: --paper-optimizer).
Writes the weights file and a report (Markdown, CSV, SVG).

data:
  --steady-state FILE     steady-state dataset (CSV, header row of names, unit row or .units sidecar)
  --transient FILE        transient dataset (same columns)
  --candidates A,B,...    candidate inputs, model names [p_rail,soi_main,q_main,q_pilot,M_e,N_e,p_im,
                          p_em,maf,u_egr,u_vgt]
  --outputs A,B,...       outputs [NOx,soot]
  --map NAME=COLUMN       read model name NAME from CSV column COLUMN (repeatable, or comma list)
  --inputs A,B,...        use exactly these inputs (skips the selection rule; table still reported)
  --input-set fmu|selection  without --inputs: fmu = the EmissionsNN FMU's 10 declared inputs (its contract;
                          the rule's verdict is reported beside them), selection = whatever the rule keeps
                          (a network for another FMU; EmissionsNN refuses a different set) [fmu]
  --xcov-threshold T      keep a candidate if in every dataset max |r| over outputs >= T [0.05]
  --epsilon E             Mahalanobis threshold; 0 disables the removal [sqrt(chi2 quantile)]
  --outlier-quantile P    chi-square quantile for the default epsilon [0.999]
  --ss-repeat K           steady-state training points repeated K times [7]
  --split TRAIN,VAL       fractions of unique points (test = rest) [0.70,0.15]
  --transient-split blocks|random  how the transient rows are split: contiguous blocks inside each segment
                          (a held-out test figure; the shipped network's) or random rows (session 9's: a test
                          row's neighbours are fitted, an interpolation test); steady-state points: at random
                          [random]
  --split-block S         with blocks: block length in seconds [20]
  --split-guard S         with blocks: training rows closer than S seconds to a validation or test row are
                          left out, a row S seconds away is kept (2.5 s: the CLD filter's 25 taps at 10 Hz) [2.5]
  --analyser-lag          train against the analysers' dynamics: each transient reading is compared with the
                          network's prediction passed through its analyser's first-order lag (delay, lag and
                          alignment from the transient file's '# sensor' and '# alignment' header lines), so the
                          network learns the engine-out value (docs/emissionsnn.md)
  --lag-block N           with --analyser-lag: consecutive transient rows per minibatch [64]
  --lag-static-weight W   with --analyser-lag: add W x (prediction - reading)^2 of each transient training row,
                          which damps the engine-out estimate's fast errors that the lag hides [0]
  --input-lags T1,T2,...  the network's memory: it also takes each input through a first-order lag of each
                          time constant T [s] (input_lag lines of the weights file; the EmissionsNN FMU keeps the
                          lags of its inputs). Without it the paper's static network of the inputs
network and optimiser:
  --hidden A,B,...        hidden layer sizes [1024,512,32]
  --output-activation X   linear | relu (the output layer; see docs/emissionsnn.md) [linear]
  --optimizer sgd|adam    SGD with momentum (the paper's) or Adam (betas 0.9, 0.999, eps 1e-8) [adam]
  --epochs N [600]  --batch N [40]  --lr X [1e-3]  --momentum X (SGD) [0.9]
  --lr-step N [100]  --lr-gamma X [0.5]  --seed N [1]
  --paper-optimizer       the paper's optimiser and schedule: SGD lr 1e-4 momentum 0.9, lr halved every 100
                          epochs, 1000 epochs (options after it override). The default, Adam lr 1e-3 under the
                          same StepLR for 600 epochs, reaches a fraction of its error (docs/emissionsnn.md)
  --paper-lr-schedule     the paper's StepLR (same as --lr-step 100 --lr-gamma 0.5; the default's too)
output:
  --out DIR               report folder [train-out]
  --weights FILE          weights file [DIR/emissions_nn.weights]
evaluation of a trained model (no training; the data options of its training, docs/emissionsnn.md):
  --evaluate              re-derive the test split of the weights file (its transient split mode, analyser lag
                          and outlier removal's epsilon from its header; --transient-split, --epsilon or
                          --outlier-quantile if given instead: a screen of other data for a retrain; the other
                          data options from the command line, warned when the split then differs) and write
                          into --out's report.md the test error against the
                          noise-free truth (the datasets' *_truth.csv of `dieselmpc dyno --truth`, when
                          present) and, with --coverage-of, the coverage
  --static-floor          with --evaluate: also the static-map floor (what any static map of the inputs could
                          score on the same rows, by k-nearest-neighbour regression of that truth from the
                          training rows; 10-60 s more)
  --truth-steady FILE     noise-free steady-state dataset [<steady-state>_truth.csv]
  --truth-transient FILE  noise-free transient dataset [<transient>_truth.csv]
  --coverage-of DIR       how much of the closed-loop runs in DIR (*.csv, e.g. the study's out/runs) lies
                          inside the training data (implies --evaluate; also writes coverage.md)
  --coverage-map IN=COL   read network input IN from run-file column COL (repeatable, or comma list); the
                          others from C.IN with C = --coverage-component [nn]. The shipped closed loop feeds
                          the network from the plant: p_rail=plant.p_rail, ..., N_e=plant.N_e_used,
                          u_egr=plant.u_egr_eff, u_vgt=plant.u_vgt_eff (docs/emissionsnn.md)
  --coverage-component C  the component prefix of unmapped inputs' columns [nn]
  --coverage-radius R     a sample is covered when a training row lies within R of it in the network's
                          z-scored input space; fixed, so denser data cannot lower the figure [0.5]
  --quiet                 no per-epoch progress
  --help                  this text
)";
}  // namespace

Command train_command(CLI::App& root) {
  using train::parse_list;
  using train::parse_number;
  auto o = std::make_shared<train::TrainCommandOptions>();
  train::TrainConfig& cfg = o->config;
  CLI::App* app = add_command(root, "train", kUsage);
  set_false(*app, "--quiet", cfg.verbose);
  path(*app, "--steady-state", cfg.steady_csv);
  path(*app, "--transient", cfg.transient_csv);
  value(*app, "--candidates", [&cfg](const std::string& s) { cfg.candidates = parse_list(s); });
  value(*app, "--outputs", [&cfg](const std::string& s) { cfg.outputs = parse_list(s); });
  value(*app, "--inputs", [&cfg](const std::string& s) { cfg.forced_inputs = parse_list(s); });
  value(*app, "--input-set", [&cfg](const std::string& v) {
    if (v == "fmu") cfg.input_set = train::TrainConfig::InputSet::Contract;
    else if (v == "selection") cfg.input_set = train::TrainConfig::InputSet::Selection;
    else throw UsageError("--input-set: expected fmu or selection, got '" + v + "'");
  });
  value(*app, "--optimizer", [&cfg](const std::string& v) {
    if (v == "sgd") cfg.opts.optimizer = train::Optimizer::Sgd;
    else if (v == "adam") cfg.opts.optimizer = train::Optimizer::Adam;
    else throw UsageError("--optimizer: expected sgd or adam, got '" + v + "'");
  });
  value(*app, "--map", [&cfg](const std::string& s) {
    for (const auto& m : parse_list(s))
      for (auto& p : train::parse_pairs("--map", m, "NAME=COLUMN")) cfg.column_map.push_back(std::move(p));
  });
  value(*app, "--xcov-threshold", [&cfg](const std::string& s) { cfg.xcov_threshold = parse_number<double>("--xcov-threshold", s); });
  value(*app, "--epsilon", [&cfg, o](const std::string& s) {
    o->outlier_removal_from_command_line = true;
    cfg.epsilon = parse_number<double>("--epsilon", s);
    if (*cfg.epsilon < 0) throw UsageError("--epsilon must be >= 0");
  });
  value(*app, "--outlier-quantile", [&cfg, o](const std::string& s) {
    o->outlier_removal_from_command_line = true;
    cfg.outlier_quantile = parse_number<double>("--outlier-quantile", s);
    if (!(cfg.outlier_quantile > 0 && cfg.outlier_quantile < 1)) throw UsageError("--outlier-quantile must be in (0, 1)");
  });
  value(*app, "--ss-repeat", [&cfg](const std::string& s) {
    cfg.ss_repeat = parse_number<std::size_t>("--ss-repeat", s);
    if (cfg.ss_repeat == 0) throw UsageError("--ss-repeat must be >= 1");
  });
  flag(*app, "--analyser-lag", [&cfg] { cfg.analyser_lag = true; });
  value(*app, "--lag-block", [&cfg](const std::string& s) {
    cfg.lag_block_rows = parse_number<std::size_t>("--lag-block", s);
    if (cfg.lag_block_rows == 0) throw UsageError("--lag-block must be >= 1");
  });
  value(*app, "--input-lags", [&cfg](const std::string& s) {
    cfg.input_lags_s.clear();
    for (const auto& item : parse_list(s)) {
      const double tau = parse_number<double>("--input-lags", item);
      if (!(tau > 0)) throw UsageError("--input-lags: time constants must be > 0 s");
      cfg.input_lags_s.push_back(tau);
    }
  });
  value(*app, "--lag-static-weight", [&cfg](const std::string& s) {
    cfg.lag_static_weight = parse_number<double>("--lag-static-weight", s);
    if (cfg.lag_static_weight < 0) throw UsageError("--lag-static-weight must be >= 0");
  });
  value(*app, "--split", [&cfg](const std::string& s) {
    const auto f = parse_list(s);
    if (f.size() != 2) throw UsageError("--split: expected TRAIN,VAL (test is the rest)");
    cfg.f_train = parse_number<double>("--split", f[0]);
    cfg.f_val = parse_number<double>("--split", f[1]);
    if (cfg.f_train <= 0 || cfg.f_val < 0 || cfg.f_train + cfg.f_val > 1.0 + 1e-12)
      throw UsageError("--split: fractions must be > 0 and sum to at most 1");
  });
  value(*app, "--transient-split", [&cfg, o](const std::string& v) {
    o->transient_split_from_command_line = true;
    if (v == "blocks") cfg.transient_split = train::TrainConfig::TransientSplit::Blocks;
    else if (v == "random") cfg.transient_split = train::TrainConfig::TransientSplit::Random;
    else throw UsageError("--transient-split: expected blocks or random, got '" + v + "'");
  });
  value(*app, "--split-block", [&cfg](const std::string& s) {
    cfg.split_block_s = parse_number<double>("--split-block", s);
    if (!(cfg.split_block_s > 0)) throw UsageError("--split-block must be > 0 (seconds)");
  });
  value(*app, "--split-guard", [&cfg](const std::string& s) {
    cfg.split_guard_s = parse_number<double>("--split-guard", s);
    if (!(cfg.split_guard_s >= 0)) throw UsageError("--split-guard must be >= 0 (seconds)");
  });
  value(*app, "--hidden", [&cfg](const std::string& s) {
    cfg.hidden.clear();
    for (const auto& h : parse_list(s)) {
      cfg.hidden.push_back(parse_number<std::size_t>("--hidden", h));
      if (cfg.hidden.back() == 0) throw UsageError("--hidden: sizes must be positive");
    }
  });
  value(*app, "--output-activation", [&cfg](const std::string& v) {
    if (v == "linear") cfg.output_activation = nn::Activation::Linear;
    else if (v == "relu") cfg.output_activation = nn::Activation::Relu;
    else throw UsageError("--output-activation: expected linear or relu, got '" + v + "'");
  });
  value(*app, "--epochs", [&cfg](const std::string& s) { cfg.opts.epochs = parse_number<std::size_t>("--epochs", s); });
  value(*app, "--batch", [&cfg](const std::string& s) {
    cfg.opts.batch = parse_number<std::size_t>("--batch", s);
    if (cfg.opts.batch == 0) throw UsageError("--batch must be >= 1");
  });
  value(*app, "--lr", [&cfg](const std::string& s) {
    cfg.opts.lr = parse_number<float>("--lr", s);
    if (!(cfg.opts.lr > 0)) throw UsageError("--lr must be > 0");
  });
  value(*app, "--momentum", [&cfg](const std::string& s) {
    cfg.opts.momentum = parse_number<float>("--momentum", s);
    if (cfg.opts.momentum < 0 || cfg.opts.momentum >= 1) throw UsageError("--momentum must be in [0, 1)");
  });
  flag(*app, "--paper-optimizer", [&cfg] { train::paper_optimizer(cfg.opts); });
  flag(*app, "--paper-lr-schedule", [&cfg] {
    cfg.opts.lr_step = 100;
    cfg.opts.lr_gamma = 0.5f;
  });
  value(*app, "--lr-step", [&cfg](const std::string& s) { cfg.opts.lr_step = parse_number<std::size_t>("--lr-step", s); });
  value(*app, "--lr-gamma", [&cfg](const std::string& s) {
    cfg.opts.lr_gamma = parse_number<float>("--lr-gamma", s);
    if (!(cfg.opts.lr_gamma > 0)) throw UsageError("--lr-gamma must be > 0");
  });
  value(*app, "--seed", [&cfg](const std::string& s) { cfg.opts.seed = parse_number<std::uint64_t>("--seed", s); });
  path(*app, "--out", cfg.out_dir);
  path(*app, "--weights", cfg.weights);
  value(*app, "--coverage-of", [o](const std::string& s) {
    o->coverage_of = s;
    o->evaluate = true;
  });
  set_true(*app, "--evaluate", o->evaluate);
  set_true(*app, "--static-floor", o->static_floor);
  path(*app, "--truth-steady", o->truth_steady);
  path(*app, "--truth-transient", o->truth_transient);
  text(*app, "--coverage-component", o->coverage_component);
  value(*app, "--coverage-radius", [o](const std::string& s) {
    o->coverage_radius_z = train::parse_number<double>("--coverage-radius", s);
    if (!(o->coverage_radius_z > 0)) throw UsageError("--coverage-radius must be > 0 (a z-space distance)");
  });
  value(*app, "--coverage-map", [o](const std::string& s) {
    for (auto& p : train::parse_pairs("--coverage-map", s, "IN=COLUMN")) o->coverage_map.push_back(std::move(p));
  });
  Command c{app, kUsage, nullptr, [o] { return train::run(*o); }};
  c.command_line = &cfg.command_line;
  return c;
}

}  // namespace dieselmpc::cli

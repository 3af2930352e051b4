#include "dieselmpc/train/command.hpp"

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <cmath>
#include <exception>
#include <limits>
#include <numbers>
#include <optional>
#include <iostream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include <fstream>
#include <sstream>

#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/text/number.hpp"
#include "dieselmpc/common/usage_error.hpp"
#include "dieselmpc/emissionsnn/mlp_inference.hpp"
#include "dieselmpc/train/coverage.hpp"
#include "dieselmpc/train/input_memory.hpp"
#include "dieselmpc/train/static_floor.hpp"
#include "dieselmpc/train/train_pipeline.hpp"

namespace dieselmpc::train {

std::vector<std::string> parse_list(const std::string& s) {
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
T parse_number(const std::string& opt, const std::string& v) {
  T x{};
  auto [p, ec] = std::from_chars(v.data(), v.data() + v.size(), x);
  if (ec != std::errc() || p != v.data() + v.size()) throw UsageError(std::string(opt) + ": '" + std::string(v) + "' is not a valid number");
  if constexpr (std::is_floating_point_v<T>)
    if (!std::isfinite(x)) throw UsageError(std::string(opt) + ": value must be finite");
  return x;
}
template double parse_number<double>(const std::string&, const std::string&);
template float parse_number<float>(const std::string&, const std::string&);
template std::size_t parse_number<std::size_t>(const std::string&, const std::string&);

std::vector<std::pair<std::string, std::string>> parse_pairs(const std::string& opt, const std::string& list,
                                                             const std::string& what) {
  std::vector<std::pair<std::string, std::string>> pairs;
  std::size_t at = 0;
  while (at <= list.size()) {
    const std::size_t comma = std::min(list.find(',', at), list.size());
    const std::string m = list.substr(at, comma - at);
    const auto eq = m.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == m.size())
      throw UsageError(opt + ": expected " + what + ", got '" + m + "'");
    pairs.emplace_back(m.substr(0, eq), m.substr(eq + 1));
    at = comma + 1;
  }
  return pairs;
}

namespace {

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
  const Eigen::MatrixXd engine = engine_predictions(d, inf);  // the network's output: the engine-out value
  for (int sub = 0; sub < 2; ++sub) {
    const csv::Table& truth = sub == 0 ? tt : st;
    const auto& file_rows = sub == 0 ? d.test_rows_transient : d.test_rows_steady;
    const Eigen::Index col0 = sub == 0 ? 0 : static_cast<Eigen::Index>(d.n_test_transient);
    for (std::size_t o = 0; o < cfg.outputs.size(); ++o) {
      const std::string& name = cfg.outputs[o];
      const std::vector<double>& truth_col = dataset_column(truth, name, cfg);  // the dataset's --map holds for its truth
      std::vector<double> meas, pred;
      for (std::size_t k = 0; k < file_rows.size(); ++k) {
        if (file_rows[k] >= truth.rows())
          throw std::runtime_error(truth.source + ": fewer rows than the dataset (row " + std::to_string(file_rows[k]) + ")");
        const Eigen::Index c = col0 + static_cast<Eigen::Index>(k);
        meas.push_back(truth_col[file_rows[k]]);
        pred.push_back(engine(static_cast<Eigen::Index>(o), c));
      }
      rows.push_back({sub == 0 ? "transient" : "steady state", name, truth.unit(column_name(cfg, name)), error_metrics(meas, pred)});
    }
  }
  return "## Test error against the noise-free truth\n\nThe same test rows: the network's output from their measured inputs "
         "(never through an analyser's lag, also for a network trained with --analyser-lag), "
         "against the outputs before the instruments (`" + ts_truth.generic_string() + "`, `" + ss_truth.generic_string() +
         "`: no noise, no analyser delay or lag; the steady-state truth is the mean over the averaging window).\n\n" +
         metrics_markdown(rows);
}

// The evaluation mode: the test error against the truth and the closed-loop coverage of a trained model.
void run_evaluation(const TrainCommandOptions& o, std::ostream& log) {
  // A network trained against the analysers' lag is evaluated the same way (its weights file says so).
  TrainConfig cfg = o.config;
  const std::filesystem::path &truth_transient = o.truth_transient, &truth_steady = o.truth_steady, &coverage_of = o.coverage_of;
  const std::string& coverage_component = o.coverage_component;
  const auto& coverage_map = o.coverage_map;
  const std::filesystem::path weights = cfg.weights.empty() ? cfg.out_dir / "emissions_nn.weights" : cfg.weights;
  const nn::NetworkWeights w = nn::read_weights(weights);
  if (trained_with_analyser_lag(w)) cfg.analyser_lag = true;
  if (!o.outlier_removal_from_command_line) {  // the training rows are the weights' own too ...
    use_recorded_outlier_removal(w, cfg);
    if (cfg.epsilon)
      log << "train: outlier removal as " << weights.string() << " records it (Mahalanobis epsilon "
          << text::general(*cfg.epsilon, 6) << "; --epsilon to re-derive others)\n";
  }  // ... unless the command line asks for another removal
  // A network with memory takes the lags it was trained with (its input_lag lines), re-derived from the datasets.
  cfg.input_lags_s = recorded_input_lags(w, weights.string());
  if (!o.config.input_lags_s.empty() && o.config.input_lags_s != cfg.input_lags_s)
    throw std::runtime_error("--input-lags: " + weights.string() + " was trained with " +
                     (cfg.input_lags_s.empty() ? std::string("no input lags") : "other input lags (its input_lag lines)") +
                     "; an evaluation takes the weights' own (leave --input-lags out)");
  use_recorded_split(w, cfg);  // the test split is the weights' own (its seed too) ...
  if (o.transient_split_from_command_line) {  // ... unless the command line names one
    cfg.transient_split = o.config.transient_split;
    cfg.split_block_s = o.config.split_block_s;
    cfg.split_guard_s = o.config.split_guard_s;
    log << "train: the transient split is the command line's (--transient-split), not necessarily the one " << weights.string()
        << " records\n";
  }
  PreparedData prepared = prepare_data(cfg, log);
  const TrainResult& res = prepared.res;
  {
    // A command line's data options (e.g. --epsilon) override the weights' records, so a screen can re-derive other
    // training rows with a network's normalisation; say so when the split is not the one the weights were trained on.
    const std::string recorded = w.provenance_value("split"), derived =
        "train/val/test transient " + std::to_string(res.ts_split.train) + "/" + std::to_string(res.ts_split.val) + "/" +
        std::to_string(res.ts_split.test) + " steady " + std::to_string(res.ss_split.train) + "/" + std::to_string(res.ss_split.val) +
        "/" + std::to_string(res.ss_split.test);
    if (!recorded.empty() && recorded.rfind(derived + " ", 0) != 0)  // whole fields: ".../3" is not ".../30"
      log << "train: warning: the re-derived split (" << derived << ") is not the one " << weights.string() << " records ("
          << recorded << "): the data options differ from its training's (e.g. --epsilon), so its test figures here are not "
          << "of its own held-out rows\n";
  }
  if (cfg.analyser_lag) {
    // The filters the network was trained through are the weights' (their provenance line); the evaluated file's
    // header must give the same, or the lagged test figures would be of another instrument.
    const std::string trained = w.provenance_value("analyser_lag");
    const std::string data = describe_lag(cfg.outputs, prepared.lags, prepared.filters);
    if (trained != data)
      throw std::runtime_error(weights.string() + " was trained through the analysers' lag '" + trained + "', but " +
                               cfg.transient_csv.string() + "'s header gives '" + data +
                               "': evaluate it on data from the same instruments (or retrain on this file)");
  }
  const std::filesystem::path report = cfg.out_dir / "report.md";
  std::filesystem::create_directories(cfg.out_dir);  // the sections below go into its report.md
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
  auto [names, mean, sd] = input_normalisation(w);
  if (names != res.inputs)
    throw std::runtime_error(weights.string() + ": its inputs are not those the data options select (train it with "
                             "the same options, or pass the same --inputs)");
  // The distances and the coverage are in the measured inputs' space (issue 12 item 2: "the ten NN inputs"), also for
  // a network with memory, whose lagged inputs are the last ones.
  const std::size_t n_measured = prepared.n_measured_inputs();
  names.resize(n_measured);
  mean.resize(n_measured);
  sd.resize(n_measured);
  const Eigen::Index n_ts = static_cast<Eigen::Index>(res.ts_split.train), n_ss = static_cast<Eigen::Index>(res.ss_split.train);
  const Eigen::Index n_in = static_cast<Eigen::Index>(n_measured);
  Eigen::MatrixXd ref(n_in, n_ts + n_ss);
  ref << prepared.Xtr.topLeftCorner(n_in, n_ts), prepared.Xtr.middleCols(n_ts, n_ss).topRows(n_in);  // the steady-state repeats once
  {
    // The test rows' error against their distance to the training rows: what the coverage radius rests on.
    Eigen::VectorXd m(static_cast<Eigen::Index>(names.size())), s(m.size());
    for (std::size_t k = 0; k < names.size(); ++k) {
      m[static_cast<Eigen::Index>(k)] = mean[k];
      s[static_cast<Eigen::Index>(k)] = sd[k];
    }
    const Eigen::MatrixXd Rz = (ref.colwise() - m).array().colwise() / s.array();
    const Eigen::MatrixXd Qz = (prepared.Xte.topRows(n_in).colwise() - m).array().colwise() / s.array();
    const std::vector<double> dist = nearest_neighbour_distances(Rz, Qz, false);
    nn::MlpInference inf = nn::MlpInference::from_file(weights);
    // Against the readings: with the analyser lag, the transient rows' lagged predictions.
    const Eigen::MatrixXd pred = reading_predictions(prepared, inf);
    std::vector<std::optional<InjectedNoise>> noise;
    std::vector<std::string> units;
    for (std::size_t k = 0; k < cfg.outputs.size(); ++k) {
      noise.push_back(injected_noise(cfg.transient_csv, cfg.outputs[k]));
      units.push_back(prepared.unit[cfg.candidates.size() + k]);
    }
    const std::vector<double> edges{0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0, std::numeric_limits<double>::infinity()};
    std::string md = error_by_distance_markdown(
        error_by_distance(dist, prepared.Yte, pred, prepared.n_test_transient, noise, edges), cfg.outputs, units,
        o.coverage_radius_z);
    // The check the radius stands on: all test rows within it, per subset, against their noise floor.
    const DistanceBin in = error_by_distance(dist, prepared.Yte, pred, prepared.n_test_transient, noise,
                                             {0, o.coverage_radius_z, std::numeric_limits<double>::infinity()})[0];
    md += "\nTest rows within the coverage radius " + text::general(o.coverage_radius_z, 3) + ":";
    for (int sub = 0; sub < 2; ++sub) {
      md += std::string(sub == 0 ? " transient " : "; steady state ") + std::to_string(in.n[sub]) + " rows";
      for (std::size_t k = 0; k < cfg.outputs.size(); ++k) {
        md += ", " + cfg.outputs[k] + " MAE " + text::general(in.mae[sub][k], 3) + " " + units[k];
        if (in.floor[sub][k] > 0) md += " (" + text::general(in.mae[sub][k] / in.floor[sub][k], 3) + "x the floor)";
      }
    }
    md += ".\n";
    put_report_section(report, "## Test error by distance to the training data", md + "\n(`" + cfg.command_line + "`)\n");
    log << md << '\n';
    // With closed-loop segments: the transient test rows of the open-loop program and of the segments apart.
    const csv::Table ts_table = csv::read_csv(cfg.transient_csv);
    const auto time_col = ts_table.find("time");
    const Segments seg = time_col ? transient_segments(cfg.transient_csv, ts_table.data[*time_col]) : Segments{};
    const std::size_t first_segment = seg.first.empty() ? 0 : seg.last[0] + 1;
    if (first_segment > 0 && first_segment < seg.first.size()) {
      std::string t = "## Transient test error: open-loop program and closed-loop segments\n\n"
                      "The transient test rows of the open-loop program (rows before " + std::to_string(first_segment) +
                      ") and of the `--closed-loop` segments, each against its reading (as above), with the raw-sample floor, and the "
                      "network's own output against the noise-free truth (as in that section; when the truth file is there). The "
                      "last column is what an exact engine-out model would score: the truth itself" +
                      std::string(prepared.filters.empty() ? "" : " through the same analysers' lag") +
                      " against the same readings, as a multiple of the floor: about 1 when the comparison is right (the 10 Hz lag "
                      "filter is exact for inputs linear between samples; the cell integrates at 100 Hz), and about what a network "
                      "with the engine's whole information could score.\n\n"
                      "| rows | n | output | MAE | floor | MAE / floor | MAE against the truth | exact model / floor |\n"
                      "|---|---:|---|---:|---:|---:|---:|---:|\n";
      std::optional<csv::Table> truth;
      if (const auto tp = truth_transient.empty() ? truth_beside(cfg.transient_csv) : truth_transient; std::filesystem::exists(tp))
        truth = csv::read_csv(tp);
      const Eigen::MatrixXd engine = engine_predictions(prepared, inf);
      // The truth of every file row as the readings' comparison sees it (through the analysers' lag when trained so).
      std::vector<const std::vector<double>*> truth_cols(cfg.outputs.size(), nullptr);
      Eigen::MatrixXd truth_read;
      if (truth) {
        truth_read.setZero(static_cast<Eigen::Index>(cfg.outputs.size()), prepared.Xts_all.cols());
        for (std::size_t k = 0; k < cfg.outputs.size(); ++k) {
          if (!truth->find(column_name(cfg, cfg.outputs[k]))) continue;
          truth_cols[k] = &dataset_column(*truth, cfg.outputs[k], cfg);
          if (truth_cols[k]->size() != static_cast<std::size_t>(prepared.Xts_all.cols()))
            throw std::runtime_error(truth->source + ": " + std::to_string(truth_cols[k]->size()) + " rows, but " +
                                     cfg.transient_csv.string() + " has " + std::to_string(prepared.Xts_all.cols()));
          for (Eigen::Index r = 0; r < truth_read.cols(); ++r)
            truth_read(static_cast<Eigen::Index>(k), r) = (*truth_cols[k])[static_cast<std::size_t>(r)];
        }
        if (!prepared.filters.empty()) truth_read = apply_lag(truth_read, prepared.filters, prepared.ts_segments);
      }
      for (int part = 0; part < 3; ++part)  // open loop, closed loop, all
        for (std::size_t k = 0; k < cfg.outputs.size(); ++k) {
          double sum_abs = 0, sum_sd = 0, sum_truth = 0, sum_exact = 0;
          std::size_t count = 0;
          const std::vector<double>* truth_col = truth_cols[k];
          for (std::size_t j = 0; j < prepared.n_test_transient; ++j) {
            const std::size_t row = prepared.test_rows_transient[j];
            if (part < 2 && (row >= first_segment) != (part == 1)) continue;
            const double m = prepared.Yte(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(j));
            sum_abs += std::abs(pred(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(j)) - m);
            if (noise[k]) sum_sd += noise[k]->abs + noise[k]->rel * std::abs(m);
            if (truth_col) {
              sum_truth += std::abs(engine(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(j)) - (*truth_col)[row]);
              sum_exact += std::abs(truth_read(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(row)) - m);
            }
            ++count;
          }
          if (count == 0) continue;
          const double n = static_cast<double>(count);
          const double mae = sum_abs / n, floor = std::sqrt(2.0 / std::numbers::pi) * sum_sd / n;
          static constexpr const char* part_name[] = {"open-loop program", "closed-loop segments", "all transient test rows"};
          t += std::string("| ") + part_name[part] + " | " + std::to_string(count) + " | " + cfg.outputs[k] + " [" + units[k] +
               "] | " + text::general(mae, 4) + " | " + text::general(floor, 4) + " | " +
               (floor > 0 ? text::fixed(mae / floor, 2) : std::string("-")) + " | " +
               (truth_col ? text::general(sum_truth / n, 4) : std::string("-")) + " | " +
               (truth_col && floor > 0 ? text::fixed(sum_exact / n / floor, 2) : std::string("-")) + " |\n";
        }
      put_report_section(report, "## Transient test error: open-loop program and closed-loop segments", t + "\n(`" + cfg.command_line + "`)\n");
      log << t << '\n';
    }
    // What any static map of the inputs could score on the same rows (issue 12 item 3). On request: it costs 10-60 s,
    // several times the rest of the evaluation, and a coverage screen does not need it.
    if (o.static_floor) {
      const std::string floor_md = static_floor_section(cfg, prepared, w, inf, pred, ts_truth, ss_truth, log);
      put_report_section(report, "## Static-map floor", floor_md + "\n(`" + cfg.command_line + "`)\n");
      log << floor_md << '\n';
    }
  }
  if (coverage_of.empty()) return;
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
  const CoverageReport rep = closed_loop_coverage(names, ref, mean, sd, coverage_of, columns, o.coverage_radius_z);
  const std::string md = coverage_markdown(rep, "the run files in `" + coverage_of.generic_string() + "`");
  std::filesystem::create_directories(cfg.out_dir);
  std::ofstream(cfg.out_dir / "coverage.md") << "<!-- " << cfg.command_line << " -->\n" << md;
  put_report_section(report, "## Closed-loop coverage", md + "\n(`" + cfg.command_line + "`)\n");
  log << "train: coverage " << rep.covered() << " of " << rep.samples() << " closed-loop samples ("
      << 100.0 * rep.share() << " %), radius " << rep.radius << " (z-space); wrote " << (cfg.out_dir / "coverage.md").string()
      << " and " << report.string() << '\n';
}

}  // namespace

// The command's optimiser (issue 12, docs/emissionsnn.md "Optimiser"): Adam lr 1e-3 under the paper's StepLR
// (halved every 100 epochs) for 600 epochs. The library's TrainOptions keep the paper's SGD; --paper-optimizer
// (paper_optimizer()) restores it on the command line.
TrainCommandOptions::TrainCommandOptions() {
  config.opts.optimizer = Optimizer::Adam;
  config.opts.lr = 1e-3f;
  config.opts.lr_step = 100;
  config.opts.lr_gamma = 0.5f;
  config.opts.epochs = 600;
}

void paper_optimizer(TrainOptions& o) {
  const TrainOptions paper;  // the library's defaults are the paper's
  o.optimizer = paper.optimizer;
  o.lr = paper.lr;
  o.momentum = paper.momentum;
  o.lr_step = paper.lr_step;
  o.lr_gamma = paper.lr_gamma;
  o.epochs = paper.epochs;
}

int run(const TrainCommandOptions& o) {
  const TrainConfig& cfg = o.config;
  if (cfg.steady_csv.empty() || cfg.transient_csv.empty()) throw UsageError("--steady-state and --transient are required");
  // Without an evaluation it would be silently ignored and a whole training run instead.
  if (o.static_floor && !o.evaluate && o.coverage_of.empty()) throw UsageError("--static-floor needs --evaluate (or --coverage-of)");
  try {
    if (o.evaluate || !o.coverage_of.empty())
      run_evaluation(o, std::cout);
    else
      run_training(cfg, std::cout);
  } catch (const std::exception& e) {
    std::cerr << "dieselmpc train: error: " << e.what() << '\n';
    return 1;
  }
  return 0;
}

}  // namespace dieselmpc::train

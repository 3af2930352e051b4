#include "dieselmpc/train/train_pipeline.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <ostream>
#include <set>
#include <sstream>
#include <stdexcept>

#include "dieselmpc/common/file_crc32.hpp"
#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/emissionsnn/mlp_inference.hpp"
#include "dieselmpc/plot/figure.hpp"
#include "dieselmpc/text/number.hpp"
#include "dieselmpc/train/input_memory.hpp"

namespace dieselmpc::train {
namespace {

std::string join(const std::vector<std::string>& v, const char* sep = ",") {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : sep) + x;
  return s;
}

// "SGD lr 0.0001 momentum 0.9", "Adam lr 0.001 betas 0.9,0.999 eps 1e-08"
std::string optimizer_text(const TrainOptions& o) {
  std::ostringstream s;
  if (o.optimizer == Optimizer::Adam)
    s << "Adam lr " << o.lr << " betas " << o.adam_beta1 << "," << o.adam_beta2 << " eps " << o.adam_eps;
  else
    s << "SGD lr " << o.lr << " momentum " << o.momentum;
  return s.str();
}

void write_text(const std::filesystem::path& p, const std::string& text) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  if (!out) throw std::runtime_error(p.string() + ": cannot open for writing");
  out << text;
  if (!out) throw std::runtime_error(p.string() + ": write failed");
}

// One dataset's columns for the model names, resolved through the column map, all checked finite.
struct Columns {
  const csv::Table* table = nullptr;
  std::vector<const std::vector<double>*> col;  // per model name
  std::vector<std::string> unit;
};

Columns resolve(const csv::Table& t, const std::vector<std::string>& names, const TrainConfig& cfg) {
  Columns c;
  c.table = &t;
  for (const auto& name : names) {
    const std::vector<double>& v = dataset_column(t, name, cfg);
    const std::size_t idx = t.index(column_name(cfg, name));
    c.col.push_back(&v);
    std::string u = t.units[idx];
    for (char& ch : u)
      if (ch == ' ' || ch == '\t') ch = '_';
    c.unit.push_back(u);
  }
  return c;
}

// rows x names matrix (double) of the selected rows.
Eigen::MatrixXd gather(const Columns& c, const std::vector<std::size_t>& name_idx, const std::vector<std::size_t>& rows) {
  Eigen::MatrixXd m(static_cast<Eigen::Index>(rows.size()), static_cast<Eigen::Index>(name_idx.size()));
  for (std::size_t r = 0; r < rows.size(); ++r)
    for (std::size_t k = 0; k < name_idx.size(); ++k) m(r, k) = (*c.col[name_idx[k]])[rows[r]];
  return m;
}

std::vector<std::size_t> iota(std::size_t n) {
  std::vector<std::size_t> v(n);
  for (std::size_t i = 0; i < n; ++i) v[i] = i;
  return v;
}

}  // namespace

InputNormalisation input_normalisation(const nn::NetworkWeights& w) {
  InputNormalisation z;
  for (const auto& s : w.inputs) {
    z.names.push_back(s.name);
    z.mean.push_back(s.mean);
    z.sd.push_back(s.std);
  }
  return z;
}

std::string column_name(const TrainConfig& cfg, const std::string& name) {
  std::string column = name;
  for (const auto& [model, csv_name] : cfg.column_map)
    if (model == name) column = csv_name;
  return column;
}

void require_finite(const csv::Table& t, const std::string& column) {
  const std::vector<double>& v = t.column(column);
  for (std::size_t r = 0; r < v.size(); ++r)
    if (!std::isfinite(v[r]))
      throw std::runtime_error(t.source + ": column '" + column + "', data row " + std::to_string(r + 1) + ": value is " +
                               (std::isnan(v[r]) ? "NaN" : "infinite") + " (remove or repair the row)");
}

const std::vector<double>& dataset_column(const csv::Table& t, const std::string& name, const TrainConfig& cfg) {
  const std::string column = column_name(cfg, name);
  if (!t.find(column))
    throw std::runtime_error(t.source + ": no column '" + column + "'" +
                             (column != name ? " (mapped from '" + name + "')" : std::string()) +
                             "; columns are: " + join(t.names, ", ") + " (use --map " + name + "=COLUMN)");
  require_finite(t, column);
  return t.column(column);
}

PreparedData prepare_data(const TrainConfig& cfg, std::ostream& log) {
  if (cfg.steady_csv.empty() || cfg.transient_csv.empty())
    throw std::runtime_error("train: both a steady-state and a transient CSV are needed");
  if (cfg.outputs.empty()) throw std::runtime_error("train: no outputs given");
  if (cfg.ss_repeat == 0) throw std::runtime_error("train: --ss-repeat must be at least 1");
  {
    std::set<std::string> seen;
    for (const auto& n : cfg.candidates)
      if (!seen.insert(n).second) throw std::runtime_error("train: candidate '" + n + "' given twice");
    for (const auto& n : cfg.outputs)
      if (!seen.insert(n).second) throw std::runtime_error("train: '" + n + "' is both an input and an output, or twice");
    for (const auto& [model, column] : cfg.column_map)
      if (!seen.count(model))
        throw std::runtime_error("train: --map names '" + model + "', which is neither a candidate nor an output");
    for (const auto& n : cfg.forced_inputs)
      if (std::find(cfg.candidates.begin(), cfg.candidates.end(), n) == cfg.candidates.end())
        throw std::runtime_error("train: --inputs names '" + n + "', which is not among the candidates");
  }
  PreparedData prepared;
  TrainResult& res = prepared.res;
  csv::Table ss = csv::read_csv(cfg.steady_csv);
  csv::Table ts = csv::read_csv(cfg.transient_csv);
  std::vector<std::string> all = cfg.candidates;  // then the outputs, then the memory inputs (--input-lags)
  all.insert(all.end(), cfg.outputs.begin(), cfg.outputs.end());
  Columns css = resolve(ss, all, cfg), cts = resolve(ts, all, cfg);
  for (std::size_t k = 0; k < all.size(); ++k) {
    if (!css.unit[k].empty() && !cts.unit[k].empty() && css.unit[k] != cts.unit[k])
      throw std::runtime_error("train: '" + all[k] + "' is in [" + css.unit[k] + "] in " + ss.source + " but in [" +
                               cts.unit[k] + "] in " + ts.source);
  }
  auto unit_of = [&](std::size_t k) {
    const std::string& u = !css.unit[k].empty() ? css.unit[k] : cts.unit[k];
    return u.empty() ? std::string("unspecified") : u;
  };
  res.ss_rows = ss.rows();
  res.ts_rows = ts.rows();
  if (res.ss_rows < 3 || res.ts_rows < 3) throw std::runtime_error("train: each dataset needs at least 3 rows");
  log << "train: steady state " << ss.source << " (" << res.ss_rows << " rows), transient " << ts.source << " ("
      << res.ts_rows << " rows)\n";

  // Table 1: normalised zero-lag cross-covariance of each candidate with each output.
  const std::size_t nc = cfg.candidates.size(), no = cfg.outputs.size();
  res.xcov.candidates = cfg.candidates;
  res.xcov.outputs = cfg.outputs;
  res.xcov.datasets = {"transient", "steady state"};
  for (const Columns* c : {&cts, &css}) {
    std::vector<std::vector<double>> d(nc, std::vector<double>(no));
    for (std::size_t i = 0; i < nc; ++i)
      for (std::size_t o = 0; o < no; ++o) d[i][o] = normalized_xcov(*c->col[i], *c->col[nc + o]);
    res.xcov.value.push_back(std::move(d));
  }
  res.selection = select_inputs(res.xcov, cfg.xcov_threshold);
  if (!cfg.forced_inputs.empty()) {
    res.inputs = cfg.forced_inputs;
    res.inputs_basis = "given by --inputs";
  } else if (cfg.input_set == TrainConfig::InputSet::Selection) {
    res.inputs = res.selection.kept;
    res.inputs_basis = "the selection rule's (--input-set selection)";
    if (std::set<std::string>(res.inputs.begin(), res.inputs.end()) !=
        std::set<std::string>(cfg.contract_inputs.begin(), cfg.contract_inputs.end()))
      log << "train: warning: the selection rule keeps " << res.inputs.size() << " inputs (" << join(res.inputs, ", ")
          << "), not the EmissionsNN FMU's " << cfg.contract_inputs.size() << " (" << join(cfg.contract_inputs, ", ")
          << "): that FMU will refuse these weights (use them with an FMU that declares these inputs)\n";
  } else {
    for (const auto& n : cfg.contract_inputs)
      if (std::find(cfg.candidates.begin(), cfg.candidates.end(), n) == cfg.candidates.end())
        throw std::runtime_error("train: the EmissionsNN FMU's input '" + n + "' is not among the candidates (" +
                                 join(cfg.candidates, ", ") + "): the FMU takes exactly " + join(cfg.contract_inputs, ", ") +
                                 "; add it to --candidates (or --map it to your column), or pass --input-set selection "
                                 "or --inputs for a network meant for another FMU");
    res.inputs = cfg.contract_inputs;
    std::vector<std::string> extra, missing;
    for (const auto& n : res.selection.kept)
      if (std::find(res.inputs.begin(), res.inputs.end(), n) == res.inputs.end()) extra.push_back(n);
    for (const auto& n : res.inputs)
      if (std::find(res.selection.kept.begin(), res.selection.kept.end(), n) == res.selection.kept.end()) missing.push_back(n);
    res.inputs_basis = "the EmissionsNN FMU's contract (--input-set fmu); ";
    if (extra.empty() && missing.empty()) {
      res.inputs_basis += "the selection rule alone keeps the same set";
    } else {
      res.inputs_basis += "the selection rule alone would keep " + std::to_string(res.selection.kept.size()) + " (" +
                          (extra.empty() ? "" : "adding " + join(extra, ", ")) + (extra.empty() || missing.empty() ? "" : "; ") +
                          (missing.empty() ? "" : "dropping " + join(missing, ", ")) + "), which the FMU would refuse";
      log << "train: note: " << res.inputs_basis << '\n';
    }
  }
  if (res.inputs.empty()) throw std::runtime_error("train: no input passes the selection rule (lower --xcov-threshold)");
  // The transient file's time column and its runs (each started in steady state; read from its header once, when a
  // feature below needs them: the memory, the block-wise split, the analysers' lag).
  std::optional<std::vector<double>> ts_time;
  if (const auto time_idx = ts.find("time")) ts_time = ts.data[*time_idx];
  std::optional<Segments> ts_runs;
  auto runs = [&]() -> const Segments& {
    if (!ts_runs) ts_runs = transient_segments(cfg.transient_csv, *ts_time);
    return *ts_runs;
  };
  // The network's memory (--input-lags): each measured input through first-order lags, as derived columns of both
  // files (a steady-state point is settled: its lag is the value itself). After Table 1 and the selection, which are
  // the paper's, of the measured candidates.
  const std::size_t n_measured = res.inputs.size();
  const std::vector<LaggedInput> memory = lagged_inputs(res.inputs, cfg.input_lags_s);
  if (!memory.empty()) {
    if (!ts_time || ts_time->size() < 2 || !((*ts_time)[1] > (*ts_time)[0]))
      throw std::runtime_error(ts.source + ": --input-lags needs the transient file's increasing 'time' column");
    for (const auto& m : memory) {
      for (const csv::Table* t : {&ts, &ss})
        if (t->find(m.name))
          throw std::runtime_error(t->source + ": has a column '" + m.name + "', the name of a --input-lags input (rename it)");
      const std::vector<double> x_ts = dataset_column(ts, m.source, cfg), x_ss = dataset_column(ss, m.source, cfg);
      const std::size_t k = static_cast<std::size_t>(std::find(all.begin(), all.end(), m.source) - all.begin());
      ts.add_column(m.name, cts.unit[k], lag_column(x_ts, *ts_time, runs(), m.tau_s));
      ss.add_column(m.name, css.unit[k], x_ss);
      all.push_back(m.name);
      res.inputs.push_back(m.name);
    }
    css = resolve(ss, all, cfg);  // add_column may have moved the columns the pointers point to
    cts = resolve(ts, all, cfg);
    prepared.memory = memory;
    log << "train: input memory: " << memory.size() << " lagged inputs (--input-lags), e.g. " << memory.front().name << '\n';
  }
  log << "train: inputs (" << res.inputs.size() << "): " << join(res.inputs, ", ");
  if (cfg.forced_inputs.empty())
    log << "; dropped by |r| < " << cfg.xcov_threshold << ": " << (res.selection.dropped.empty() ? "none" : join(res.selection.dropped, ", "));
  log << '\n';
  std::vector<std::size_t> in_idx, out_idx;
  for (const auto& n : res.inputs)
    in_idx.push_back(static_cast<std::size_t>(std::find(all.begin(), all.end(), n) - all.begin()));
  for (std::size_t o = 0; o < no; ++o) out_idx.push_back(nc + o);
  // Mahalanobis outlier removal of transient points against the steady-state inputs: the measured ones (a
  // steady-state point's lag equals its input, so with the memory the steady-state covariance would be singular).
  const std::vector<std::size_t> measured_idx(in_idx.begin(), in_idx.begin() + static_cast<std::ptrdiff_t>(n_measured));
  const std::vector<std::string> measured_names(res.inputs.begin(), res.inputs.begin() + static_cast<std::ptrdiff_t>(n_measured));
  const Eigen::MatrixXd ss_in = gather(css, measured_idx, iota(res.ss_rows));
  res.epsilon = cfg.epsilon ? *cfg.epsilon : std::sqrt(chi_square_quantile(cfg.outlier_quantile, n_measured));
  std::vector<std::size_t> ts_keep;
  if (res.epsilon > 0.0) {
    const Gaussian gss = fit_gaussian(ss_in);
    const std::vector<double> r = mahalanobis(gather(cts, measured_idx, iota(res.ts_rows)), gss, measured_names);
    for (std::size_t i = 0; i < r.size(); ++i)
      if (!(r[i] > res.epsilon)) ts_keep.push_back(i);
  } else {
    ts_keep = iota(res.ts_rows);
  }
  res.ts_removed = res.ts_rows - ts_keep.size();
  log << "train: Mahalanobis epsilon " << text::general(res.epsilon, 4) << " removed " << res.ts_removed << " of "
      << res.ts_rows << " transient points\n";
  if (ts_keep.size() < 3) throw std::runtime_error("train: fewer than 3 transient points left after outlier removal (raise --epsilon)");

  // Split each dataset 70/15/15 on its unique points (stratified, so both subsets appear in every
  // split); then repeat the steady-state training points ss_repeat times. Duplicating before the
  // split would put copies of one test point into the training set.
  // The random transient permutation is drawn in both modes, so the steady-state split (drawn next from the
  // same stream) is the same whichever way the transient rows are split.
  Rng split_rng(cfg.opts.seed, RngStream::Split);
  SplitIndices tsi = split_indices(ts_keep.size(), cfg.f_train, cfg.f_val, split_rng);
  for (auto* v : {&tsi.train, &tsi.val, &tsi.test})
    for (auto& i : *v) i = ts_keep[i];
  const SplitIndices ssi = split_indices(res.ss_rows, cfg.f_train, cfg.f_val, split_rng);
  if (cfg.transient_split == TrainConfig::TransientSplit::Blocks) {
    if (!ts_time || ts_time->size() < 2 || !((*ts_time)[1] > (*ts_time)[0]))
      throw std::runtime_error(ts.source + ": the block-wise transient split needs an increasing 'time' column "
                                           "(or --transient-split random)");
    const double h = (*ts_time)[1] - (*ts_time)[0];
    if (!(cfg.split_block_s >= h)) throw std::runtime_error("train: --split-block is shorter than the transient file's sample period");
    const auto block_rows = static_cast<std::size_t>(std::llround(cfg.split_block_s / h));
    const auto guard_rows = static_cast<std::size_t>(std::llround(std::max(0.0, cfg.split_guard_s) / h));
    Rng block_rng(cfg.opts.seed, RngStream::BlockSplit);
    const BlockSplit bs = split_blocks(ts_keep, runs().first, block_rows, guard_rows,
                                       cfg.f_train, cfg.f_val, block_rng);
    tsi = bs.split;
    if (tsi.train.empty() || (cfg.f_val > 0 && tsi.val.empty()) || tsi.test.empty())
      throw std::runtime_error(ts.source + ": the block-wise transient split of " + std::to_string(ts_keep.size()) + " rows into " +
                               std::to_string(bs.blocks) + " blocks of " + text::general(cfg.split_block_s) +
                               " s leaves the training, validation or test subset empty (" + std::to_string(tsi.train.size()) + "/" +
                               std::to_string(tsi.val.size()) + "/" + std::to_string(tsi.test.size()) +
                               "): give a shorter --split-block, or --transient-split random");
    res.ts_split_text = "blocks of " + text::general(cfg.split_block_s) + " s (" + std::to_string(block_rows) + " rows, " +
                        std::to_string(bs.blocks) + " blocks inside the segments), training rows within " +
                        text::general(cfg.split_guard_s) + " s of a held-out row left out: " + std::to_string(bs.guard_dropped);
  } else {
    res.ts_split_text = "random rows";
  }
  res.ts_split = {tsi.train.size(), tsi.val.size(), tsi.test.size()};
  res.ss_split = {ssi.train.size(), ssi.val.size(), ssi.test.size()};

  auto stack = [&](const std::vector<std::size_t>& t, const std::vector<std::size_t>& s, std::size_t rep,
                   const std::vector<std::size_t>& cols) {
    const Eigen::MatrixXd a = gather(cts, cols, t), b = gather(css, cols, s);
    Eigen::MatrixXd m(a.rows() + b.rows() * static_cast<Eigen::Index>(rep), a.cols());
    m.topRows(a.rows()) = a;
    for (std::size_t k = 0; k < rep; ++k) m.middleRows(a.rows() + b.rows() * static_cast<Eigen::Index>(k), b.rows()) = b;
    return Eigen::MatrixXd(m.transpose());  // dims x samples
  };
  prepared.Xtr = stack(tsi.train, ssi.train, cfg.ss_repeat, in_idx);
  prepared.Ytr = stack(tsi.train, ssi.train, cfg.ss_repeat, out_idx);
  prepared.Xva = stack(tsi.val, ssi.val, 1, in_idx);
  prepared.Yva = stack(tsi.val, ssi.val, 1, out_idx);
  prepared.Xte = stack(tsi.test, ssi.test, 1, in_idx);
  prepared.Yte = stack(tsi.test, ssi.test, 1, out_idx);
  prepared.n_test_transient = tsi.test.size();
  prepared.test_rows_transient = tsi.test;
  prepared.test_rows_steady = ssi.test;
  prepared.train_rows_transient = tsi.train;
  prepared.val_rows_transient = tsi.val;
  prepared.train_rows_steady = ssi.train;
  prepared.in_idx = in_idx;
  for (std::size_t k = 0; k < all.size(); ++k) prepared.unit.push_back(unit_of(k));
  prepared.Xts_all = gather(cts, in_idx, iota(res.ts_rows)).transpose();
  prepared.Yts_all = gather(cts, out_idx, iota(res.ts_rows)).transpose();
  if (cfg.analyser_lag) {
    if (!ts_time) throw std::runtime_error(ts.source + ": --analyser-lag needs the transient file's 'time' column");
    const std::vector<double>& time = *ts_time;
    if (time.size() < 2 || !(time[1] > time[0]))
      throw std::runtime_error(ts.source + ": --analyser-lag needs an increasing 'time' column");
    const double h = time[1] - time[0];
    prepared.ts_segments = runs();
    for (const auto& o : cfg.outputs) {
      const auto lag = analyser_lag(cfg.transient_csv, o);
      if (!lag)
        throw std::runtime_error(ts.source + ": --analyser-lag: the header has no '# sensor " + o +
                                 " [...]: ...; delay ... s, lag ... s' line (dieselmpc dyno writes one per instrument)");
      prepared.lags.push_back(*lag);
      prepared.filters.push_back(lag_filter(*lag, h));
    }
    log << "train: analyser lag: " << describe_lag(cfg.outputs, prepared.lags, prepared.filters) << '\n';
  }
  res.train_rows = static_cast<std::size_t>(prepared.Xtr.cols());
  log << "train: split transient (" << res.ts_split_text << ") " << res.ts_split.train << "/" << res.ts_split.val << "/" << res.ts_split.test
      << ", steady state " << res.ss_split.train << "/" << res.ss_split.val << "/" << res.ss_split.test << " (x"
      << cfg.ss_repeat << " in training: " << res.train_rows << " training rows)\n";

  return prepared;
}

Eigen::MatrixXd predict_columns(const Eigen::MatrixXd& X, nn::MlpInference& inf) {
  if (static_cast<std::size_t>(X.rows()) != inf.input_count())
    throw std::runtime_error("predict_columns: " + std::to_string(X.rows()) + " input rows for a network of " +
                             std::to_string(inf.input_count()) + " inputs");
  Eigen::MatrixXd P(static_cast<Eigen::Index>(inf.output_count()), X.cols());
  std::vector<double> x(inf.input_count()), y(inf.output_count());
  for (Eigen::Index j = 0; j < X.cols(); ++j) {
    for (std::size_t i = 0; i < x.size(); ++i) x[i] = X(static_cast<Eigen::Index>(i), j);
    inf.predict(x, y);
    for (std::size_t k = 0; k < y.size(); ++k) P(static_cast<Eigen::Index>(k), j) = y[k];
  }
  return P;
}

Eigen::MatrixXd engine_predictions(const PreparedData& d, nn::MlpInference& inf) { return predict_columns(d.Xte, inf); }

Eigen::MatrixXd reading_predictions(const PreparedData& d, nn::MlpInference& inf) {
  Eigen::MatrixXd P = engine_predictions(d, inf);
  if (d.filters.empty()) return P;
  if (d.filters.size() != inf.output_count())
    throw std::runtime_error("reading_predictions: the network's outputs do not match the prepared data's analysers");
  const Eigen::MatrixXd engine = predict_columns(d.Xts_all, inf);
  const Eigen::MatrixXd lagged = apply_lag(engine, d.filters, d.ts_segments);
  for (std::size_t k = 0; k < d.n_test_transient; ++k)
    P.col(static_cast<Eigen::Index>(k)) = lagged.col(static_cast<Eigen::Index>(d.test_rows_transient[k]));
  return P;
}

bool trained_with_analyser_lag(const nn::NetworkWeights& w) { return !w.provenance_value("analyser_lag").empty(); }

void use_recorded_split(const nn::NetworkWeights& w, TrainConfig& cfg) {
  // The split is drawn from the training's seed: a different --seed would re-derive a "test" set of mostly training rows.
  if (const std::string seed = w.provenance_value("seed"); !seed.empty()) {
    std::uint64_t v = 0;
    std::istringstream in(seed);
    if (!(in >> v) || !(in >> std::ws).eof()) throw std::runtime_error("weights file: cannot read its seed line: " + seed);
    cfg.opts.seed = v;
  }
  const std::string split = w.provenance_value("split");
  const std::size_t at = split.find("transient split blocks of ");
  if (at == std::string::npos) {
    cfg.transient_split = TrainConfig::TransientSplit::Random;  // "transient split random rows", or before session 10
    return;
  }
  auto number_after = [&](const std::string& key) {
    const std::size_t k = split.find(key, at);
    double v = 0;
    if (k == std::string::npos || !(std::istringstream(split.substr(k + key.size())) >> v) || !std::isfinite(v))
      throw std::runtime_error("weights file: cannot read '" + key + "...' from its split line: " + split);
    return v;
  };
  cfg.transient_split = TrainConfig::TransientSplit::Blocks;
  cfg.split_block_s = number_after("transient split blocks of ");
  cfg.split_guard_s = number_after("training rows within ");
}

void use_recorded_outlier_removal(const nn::NetworkWeights& w, TrainConfig& cfg) {
  const std::string outliers = w.provenance_value("outliers");
  if (outliers.empty()) return;
  // "mahalanobis epsilon <epsilon> removed <count>", as run_training writes it; anything else is not this tool's line.
  std::istringstream in(outliers);
  std::string mahalanobis, epsilon_word, removed;
  double epsilon = -1;
  std::size_t count = 0;
  if (!(in >> mahalanobis >> epsilon_word >> epsilon >> removed >> count) || mahalanobis != "mahalanobis" ||
      epsilon_word != "epsilon" || removed != "removed" || !std::isfinite(epsilon) || epsilon < 0 || !(in >> std::ws).eof())
    throw std::runtime_error("weights file: cannot read the outlier removal's epsilon from its outliers line '" + outliers +
                             "' (give --epsilon E to evaluate with another removal)");
  cfg.epsilon = epsilon;
}

TrainResult run_training(const TrainConfig& cfg, std::ostream& log) {
  PreparedData prepared = prepare_data(cfg, log);
  TrainResult res = std::move(prepared.res);
  const std::vector<std::size_t>& in_idx = prepared.in_idx;
  auto unit_of = [&](std::size_t k) { return prepared.unit[k]; };
  const std::size_t nc = cfg.candidates.size(), no = cfg.outputs.size(), d = in_idx.size();
  const Eigen::MatrixXd &Xtr = prepared.Xtr, &Ytr = prepared.Ytr, &Xva = prepared.Xva, &Yva = prepared.Yva;
  const Eigen::MatrixXd &Xte = prepared.Xte, &Yte = prepared.Yte;

  const ZScore zin = fit_zscore(Xtr, res.inputs, "input");
  const ZScore zout = fit_zscore(Ytr, cfg.outputs, "output");

  std::vector<std::size_t> sizes{d};
  sizes.insert(sizes.end(), cfg.hidden.begin(), cfg.hidden.end());
  sizes.push_back(no);
  Mlp net = Mlp::zeros(sizes, Activation::Relu, cfg.output_activation);
  Rng init_rng(cfg.opts.seed, RngStream::Init);
  init_like_pytorch(net, init_rng);

  std::string arch;
  for (auto s : sizes) arch += (arch.empty() ? "" : "-") + std::to_string(s);
  log << "train: " << arch << " ReLU (output " << nn::to_string(cfg.output_activation) << "), " << cfg.opts.epochs
      << " epochs, batch " << cfg.opts.batch << ", " << optimizer_text(cfg.opts) << ", lr x" << cfg.opts.lr_gamma << " every " << cfg.opts.lr_step << " epochs, seed " << cfg.opts.seed << '\n';
  const auto t0 = std::chrono::steady_clock::now();
  ProgressFn progress;
  if (cfg.verbose)
    progress = [&](const EpochStats& s) {
      const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const double eta = el / static_cast<double>(s.epoch) * static_cast<double>(cfg.opts.epochs - s.epoch);
      log << "epoch " << s.epoch << "/" << cfg.opts.epochs << "  lr " << text::general(s.lr, 3) << "  train "
          << text::fixed(s.train_loss, 6) << "  val " << text::fixed(s.val_loss, 6) << "  (" << text::fixed(s.seconds, 2)
          << " s, ETA " << text::fixed(eta, 0) << " s)\n"
          << std::flush;
    };
  if (prepared.filters.empty()) {
    res.history = train(net, apply_zscore(Xtr, zin), apply_zscore(Ytr, zout), apply_zscore(Xva, zin),
                        apply_zscore(Yva, zout), cfg.opts, progress);
  } else {
    // The steady-state columns follow the transient ones in Xtr / Xva (stack()).
    const Eigen::Index ntr = static_cast<Eigen::Index>(res.ts_split.train), nva = static_cast<Eigen::Index>(res.ts_split.val);
    LaggedTransient lt;
    lt.X = apply_zscore(prepared.Xts_all, zin);
    lt.Y = apply_zscore(prepared.Yts_all, zout);
    lt.train_rows = prepared.train_rows_transient;
    lt.val_rows = prepared.val_rows_transient;
    lt.segments = prepared.ts_segments;
    lt.filters = prepared.filters;
    lt.block_rows = cfg.lag_block_rows;
    lt.static_weight = cfg.lag_static_weight;
    res.history = train_lagged(net, lt, apply_zscore(Xtr.rightCols(Xtr.cols() - ntr), zin),
                               apply_zscore(Ytr.rightCols(Ytr.cols() - ntr), zout), apply_zscore(Xva.rightCols(Xva.cols() - nva), zin),
                               apply_zscore(Yva.rightCols(Yva.cols() - nva), zout), cfg.opts, progress);
  }

  // The weights file.
  nn::NetworkWeights w;
  net.to_weights(w);
  for (std::size_t k = 0; k < d; ++k) {
    // The training rows' range per input: EmissionsNN warns when a closed loop leaves it (extrapolation).
    const auto row = Xtr.row(static_cast<Eigen::Index>(k));
    w.inputs.push_back({res.inputs[k], unit_of(in_idx[k]), zin.mean[k], zin.std[k], true, row.minCoeff(), row.maxCoeff()});
  }
  for (const auto& m : prepared.memory) {  // the memory inputs: which input, through which lag
    auto it = std::find_if(w.inputs.begin(), w.inputs.end(), [&](const nn::Signal& s) { return s.name == m.name; });
    it->lag_source = m.source;
    it->lag_tau_s = m.tau_s;
  }
  for (std::size_t o = 0; o < no; ++o) w.outputs.push_back({cfg.outputs[o], unit_of(nc + o), zout.mean[o], zout.std[o]});
  auto prov = [&](const std::string& k, const std::string& v) { w.provenance.emplace_back(k, v); };
  prov("tool", "dieselmpc train (format " + std::to_string(nn::kWeightsFormatVersion) + ")");
  if (!cfg.command_line.empty()) prov("command", cfg.command_line);
  prov("seed", std::to_string(cfg.opts.seed));
  prov("dataset_steady_state", cfg.steady_csv.filename().string() + " rows " + std::to_string(res.ss_rows) + " crc32 " + crc32_hex(file_crc32(cfg.steady_csv)));
  prov("dataset_transient", cfg.transient_csv.filename().string() + " rows " + std::to_string(res.ts_rows) + " crc32 " + crc32_hex(file_crc32(cfg.transient_csv)));
  prov("selection", "min over datasets of max |xcov| >= " + text::general(cfg.xcov_threshold) + "; inputs " + res.inputs_basis +
                        "; dropped " + (res.selection.dropped.empty() ? "none" : join(res.selection.dropped)));
  prov("outliers", "mahalanobis epsilon " + text::general(res.epsilon, 6) + " removed " + std::to_string(res.ts_removed));
  prov("split", "train/val/test transient " + std::to_string(res.ts_split.train) + "/" + std::to_string(res.ts_split.val) + "/" +
                    std::to_string(res.ts_split.test) + " steady " + std::to_string(res.ss_split.train) + "/" +
                    std::to_string(res.ss_split.val) + "/" + std::to_string(res.ss_split.test) + " ss_repeat " + std::to_string(cfg.ss_repeat) +
                    "; transient split " + res.ts_split_text);
  prov("optimizer", std::string(to_string(cfg.opts.optimizer)) + " lr " + text::general(cfg.opts.lr) +
                        (cfg.opts.optimizer == Optimizer::Adam
                             ? " betas " + text::general(cfg.opts.adam_beta1) + "," + text::general(cfg.opts.adam_beta2) + " eps " + text::general(cfg.opts.adam_eps)
                             : " momentum " + text::general(cfg.opts.momentum)) +
                        " steplr " +
                        std::to_string(cfg.opts.lr_step) + " gamma " + text::general(cfg.opts.lr_gamma) + " batch " +
                        std::to_string(cfg.opts.batch) + " epochs " + std::to_string(cfg.opts.epochs) +
                        (prepared.filters.empty() ? " loss mse"
                                                  : " loss mse-through-analyser-lag block " + std::to_string(cfg.lag_block_rows) +
                                                        (cfg.lag_static_weight > 0 ? " unlagged-weight " + text::general(cfg.lag_static_weight) : "")));
  if (!prepared.filters.empty()) prov("analyser_lag", describe_lag(cfg.outputs, prepared.lags, prepared.filters));
  if (!res.history.empty())
    prov("final_loss", "train " + text::general(res.history.back().train_loss, 6) + " val " + text::general(res.history.back().val_loss, 6));

  std::filesystem::create_directories(cfg.out_dir);
  res.weights = cfg.weights.empty() ? cfg.out_dir / "emissions_nn.weights" : cfg.weights;
  if (res.weights.has_parent_path()) std::filesystem::create_directories(res.weights.parent_path());
  nn::write_weights(res.weights, w);
  log << "train: wrote " << res.weights.string() << '\n';

  // Test-split metrics from the file just written, through the inference library the FMU uses.
  nn::MlpInference inf = nn::MlpInference::from_file(res.weights);
  const std::size_t n_test_ts = prepared.n_test_transient;
  std::vector<std::vector<double>> meas(no), pred(no);
  const Eigen::MatrixXd P = reading_predictions(prepared, inf);
  for (Eigen::Index i = 0; i < Xte.cols(); ++i)
    for (std::size_t o = 0; o < no; ++o) {
      meas[o].push_back(Yte(o, i));
      pred[o].push_back(P(o, i));
    }
  for (const char* subset : {"transient", "steady state", "all"}) {
    const std::size_t a = std::string(subset) == "steady state" ? n_test_ts : 0;
    const std::size_t b = std::string(subset) == "transient" ? n_test_ts : meas[0].size();
    for (std::size_t o = 0; o < no; ++o) {
      MetricsRow r{subset, cfg.outputs[o], unit_of(nc + o), {}};
      r.m = error_metrics(std::span(meas[o]).subspan(a, b - a), std::span(pred[o]).subspan(a, b - a));
      res.metrics.push_back(r);
    }
  }

  // Files of the report.
  res.metrics_csv = cfg.out_dir / "metrics.csv";
  res.history_csv = cfg.out_dir / "history.csv";
  res.predictions_csv = cfg.out_dir / "test_predictions.csv";
  res.xcov_csv = cfg.out_dir / "xcov.csv";
  res.plot_svg = cfg.out_dir / "pred_vs_meas.svg";
  res.report_md = cfg.out_dir / "report.md";
  write_text(res.metrics_csv, metrics_csv(res.metrics));
  {
    std::string s = "epoch,lr,train_loss,val_loss,seconds\n";
    for (const auto& h : res.history)
      s += std::to_string(h.epoch) + "," + text::general(h.lr, 6) + "," + text::general(h.train_loss, 8) + "," +
           text::general(h.val_loss, 8) + "," + text::fixed(h.seconds, 4) + "\n";
    write_text(res.history_csv, s);
  }
  {
    std::string s = "subset";
    for (const auto& o : cfg.outputs) s += "," + o + "_measured," + o + "_predicted";
    s += "\n";
    for (std::size_t i = 0; i < meas[0].size(); ++i) {
      s += i < n_test_ts ? "transient" : "steady_state";
      for (std::size_t o = 0; o < no; ++o) {
        s += ',';
        s += csv::format_number(meas[o][i]);
        s += ',';
        s += csv::format_number(pred[o][i]);
      }
      s += "\n";
    }
    write_text(res.predictions_csv, s);
  }
  std::string xcov_md;
  {
    std::string s = "candidate";
    xcov_md = "| candidate |";
    std::string sep = "|---|";
    for (const auto& ds : res.xcov.datasets)
      for (const auto& o : cfg.outputs) {
        s += ",\"" + ds + " " + o + "\"";
        xcov_md += " " + ds + " " + o + " |";
        sep += "---:|";
      }
    s += ",score,kept\n";
    xcov_md += " score | kept |\n" + sep + "---:|---|\n";
    for (std::size_t c = 0; c < nc; ++c) {
      const bool kept = std::find(res.inputs.begin(), res.inputs.end(), cfg.candidates[c]) != res.inputs.end();
      s += cfg.candidates[c];
      xcov_md += "| " + cfg.candidates[c] + " [" + unit_of(c) + "] |";
      for (std::size_t ds = 0; ds < res.xcov.value.size(); ++ds)
        for (std::size_t o = 0; o < no; ++o) {
          // Appended piecewise: GCC 12 warns falsely (-Wrestrict, PR 105329) on "," + std::string.
          s += ',';
          s += text::general(res.xcov.value[ds][c][o], 4);
          xcov_md += ' ';
          xcov_md += text::fixed(res.xcov.value[ds][c][o], 2);
          xcov_md += " |";
        }
      s += "," + text::general(res.selection.score[c], 4) + "," + (kept ? "yes" : "no") + "\n";
      xcov_md += " " + text::fixed(res.selection.score[c], 3) + " | " + (kept ? "yes" : "**no**") + " |\n";
    }
    write_text(res.xcov_csv, s);
  }
  {
    // Predicted vs measured, one square panel per output: transient as dots, steady state as crosses, y = x.
    plot::Figure fig;
    fig.title = "EmissionsNN: predicted vs measured (" + arch + ")";
    fig.arrangement = plot::Arrangement::SideBySide;
    for (std::size_t o = 0; o < no; ++o) {
      plot::Panel p;
      p.title = cfg.outputs[o] + " - test split";
      p.x_label = "measured " + cfg.outputs[o] + " [" + unit_of(nc + o) + "]";
      p.y_label = "predicted " + cfg.outputs[o] + " [" + unit_of(nc + o) + "]";
      p.equal_axes = true;
      p.identity_line = true;
      plot::Series ts, ss;
      ts.label = "transient";
      ss.label = "steady state";
      for (auto* s : {&ts, &ss}) s->line = false;
      ts.marker = plot::Marker::Dot;
      ts.marker_px = 3;
      ss.marker = plot::Marker::Cross;
      ss.marker_px = 7;
      for (std::size_t i = 0; i < meas[o].size(); ++i) {
        auto& s = i < n_test_ts ? ts : ss;
        s.t.push_back(meas[o][i]);
        s.y.push_back(pred[o][i]);
      }
      for (auto* s : {&ts, &ss})
        if (!s->t.empty()) p.series.push_back(std::move(*s));
      if (!p.series.empty()) fig.panels.push_back(std::move(p));
    }
    if (!fig.panels.empty()) plot::save_svg(fig, res.plot_svg);
  }
  {
    std::ostringstream md;
    md << "# EmissionsNN training report\n\n";
    if (!cfg.command_line.empty()) md << "Command: `" << cfg.command_line << "`\n\n";
    md << "- steady-state data: `" << cfg.steady_csv.string() << "` (" << res.ss_rows << " rows)\n"
       << "- transient data: `" << cfg.transient_csv.string() << "` (" << res.ts_rows << " rows)\n"
       << "- network: " << arch << ", hidden ReLU, output " << nn::to_string(cfg.output_activation) << ", "
       << w.parameter_count() << " parameters; weights: `" << res.weights.string() << "`\n"
       << "- seed " << cfg.opts.seed << "; " << cfg.opts.epochs << " epochs, batch " << cfg.opts.batch << ", "
       << optimizer_text(cfg.opts) << ", StepLR " << cfg.opts.lr_step << " x" << cfg.opts.lr_gamma << "\n"
       << "- loss: " << (prepared.filters.empty()
                            ? std::string("MSE of the network's output against each reading")
                            : "MSE of the transient readings against the network's predictions through the analysers' lag (`--analyser-lag`; " +
                                  describe_lag(cfg.outputs, prepared.lags, prepared.filters) + "; minibatches of " +
                                  std::to_string(cfg.lag_block_rows) + " consecutive transient rows with the steady-state rows' share" +
                                  (cfg.lag_static_weight > 0 ? "; plus " + text::general(cfg.lag_static_weight) +
                                                                   " x the unlagged comparison of each transient training row"
                                                             : std::string()) + "), "
                                  "of the steady-state means against its output")
       << "\n\n";
    md << "## Normalised zero-lag cross-covariance (paper Table 1)\n\n" << xcov_md << "\n";
    md << "Selection rule: keep a candidate when in every dataset its largest |r| over the outputs is at least "
       << cfg.xcov_threshold << " (score = that minimum). Inputs: " << join(res.inputs, ", ") << " (" << res.inputs_basis << ").\n\n";
    md << "## Data\n\n- Mahalanobis outlier removal of transient points against the steady-state inputs, epsilon = "
       << text::general(res.epsilon, 4) << (cfg.epsilon ? "" : (" (sqrt of the chi-square " + text::general(cfg.outlier_quantile) + " quantile, " + std::to_string(d) + " dof)"))
       << ": removed " << res.ts_removed << " of " << res.ts_rows << ".\n"
       << "- Split (train/val/test) on unique points, per dataset: transient " << res.ts_split.train << "/" << res.ts_split.val << "/"
       << res.ts_split.test << " (" << res.ts_split_text << "), steady state " << res.ss_split.train << "/" << res.ss_split.val << "/" << res.ss_split.test
       << "; steady-state training points repeated x" << cfg.ss_repeat << " -> " << res.train_rows << " training rows.\n\n";
    md << "## Training\n\n| epoch | lr | train loss | val loss |\n|---:|---:|---:|---:|\n";
    const std::size_t every = std::max<std::size_t>(1, res.history.size() / 10);
    for (std::size_t i = 0; i < res.history.size(); ++i)
      if (i == 0 || (i + 1) % every == 0 || i + 1 == res.history.size())
        md << "| " << res.history[i].epoch << " | " << text::general(res.history[i].lr, 3) << " | " << text::fixed(res.history[i].train_loss, 6)
           << " | " << text::fixed(res.history[i].val_loss, 6) << " |\n";
    double secs = 0.0;
    for (const auto& h : res.history) secs += h.seconds;
    md << "\nLosses are MSE in normalised (z-scored) output space. Training time " << text::fixed(secs, 1) << " s ("
       << text::fixed(res.history.empty() ? 0.0 : secs / res.history.size(), 3) << " s/epoch).\n\n";
    md << "## Test-split errors (physical units, evaluated from the weights file)\n\n"
       << (prepared.filters.empty()
               ? std::string("Each test row's reading (the time-aligned transient sample, the steady-state mean) against the network's output.\n\n")
               : "Trained against the analysers' lag (" + describe_lag(cfg.outputs, prepared.lags, prepared.filters) +
                     "): each transient test reading against the network's engine-out predictions of the transient sequence passed "
                     "through its analyser's lag (the reading's prediction); each steady-state mean against the network's output. "
                     "The network's own output is the engine-out value: the section against the noise-free truth compares it with "
                     "the signal before the instruments.\n\n")
       << metrics_markdown(res.metrics)
       << "\nThe paper reports mean errors of 49.8 ppm (transient) and 129.8 ppm (steady state) for NOx and 0.45 % / 5.7 % for soot"
          " on its dynamometer data.\n\n![predicted vs measured](pred_vs_meas.svg)\n";
    write_text(res.report_md, md.str());
  }
  log << "train: report " << res.report_md.string() << '\n';
  for (const auto& r : res.metrics)
    if (r.subset != "all")
      log << "  test " << r.subset << " " << r.output << ": MAE " << text::general(r.m.mae, 4) << " " << r.unit << ", RMSE "
          << text::general(r.m.rmse, 4) << ", R2 " << text::fixed(r.m.r2, 4) << " (n=" << r.m.n << ")\n";
  return res;
}

}  // namespace dieselmpc::train

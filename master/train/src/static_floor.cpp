#include "dieselmpc/train/static_floor.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <ostream>
#include <sstream>
#include <stdexcept>

#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/text/number.hpp"

namespace dieselmpc::train {

std::string StaticEstimator::name() const {
  return (local_linear ? "local linear over " : "mean of ") + std::to_string(k);
}

double StaticFloorFigures::ratio(int subset, std::size_t output) const {
  const double f = reading.floor[subset][output];
  return f > 0 ? reading.mae[subset][output] / f : std::numeric_limits<double>::quiet_NaN();
}

double StaticFloorFigures::ratio_sum() const {
  double s = 0;
  for (int sub = 0; sub < 2; ++sub)
    for (std::size_t o = 0; o < reading.mae[sub].size(); ++o)
      if (const double r = ratio(sub, o); std::isfinite(r)) s += r;
  return s;
}

StaticFloorNeighbours static_floor_neighbours(const StaticFloorData& d, const Eigen::MatrixXd& ts_x,
                                              const Eigen::MatrixXd& ss_x, std::size_t k_max) {
  const std::size_t n_ts = static_cast<std::size_t>(ts_x.cols());
  if (ts_x.rows() != ss_x.rows()) throw std::invalid_argument("static_floor_neighbours: the two files' inputs differ in number");
  if (d.ts_train.size() + d.ss_train.size() == 0) throw std::invalid_argument("static_floor_neighbours: no training rows");
  for (const auto* rows : {&d.ts_train, &d.ts_test})
    for (std::size_t r : *rows)
      if (r >= n_ts) throw std::invalid_argument("static_floor_neighbours: a transient row beyond the inputs");
  for (const auto* rows : {&d.ss_train, &d.ss_test})
    for (std::size_t r : *rows)
      if (r >= static_cast<std::size_t>(ss_x.cols())) throw std::invalid_argument("static_floor_neighbours: a steady-state row beyond the inputs");
  if (!d.filters.empty() && d.segments.first.size() != n_ts)
    throw std::invalid_argument("static_floor_neighbours: the lag needs the transient file's segments");
  Eigen::MatrixXd ref(ts_x.rows(), static_cast<Eigen::Index>(d.ts_train.size() + d.ss_train.size()));
  std::vector<Eigen::Index> ref_of_ts(n_ts, -1);  // the reference column of a transient training row
  for (std::size_t c = 0; c < d.ts_train.size(); ++c) {
    ref.col(static_cast<Eigen::Index>(c)) = ts_x.col(static_cast<Eigen::Index>(d.ts_train[c]));
    ref_of_ts[d.ts_train[c]] = static_cast<Eigen::Index>(c);
  }
  for (std::size_t c = 0; c < d.ss_train.size(); ++c)
    ref.col(static_cast<Eigen::Index>(d.ts_train.size() + c)) = ss_x.col(static_cast<Eigen::Index>(d.ss_train[c]));

  // The rows the readings' predictions are made of: apply_lag()'s window of each test row, inside its segment.
  std::vector<char> needed(n_ts, 0);
  for (std::size_t i : d.ts_test) {
    needed[i] = 1;
    for (const LagFilter& f : d.filters) {
      const long lo = static_cast<long>(d.segments.first[i]), hi = static_cast<long>(d.segments.last[i]);
      for (std::size_t k = 0; k < f.taps.size(); ++k)
        needed[static_cast<std::size_t>(std::clamp(static_cast<long>(i) + f.future - static_cast<long>(k), lo, hi))] = 1;
    }
  }
  StaticFloorNeighbours nb;
  for (std::size_t r = 0; r < n_ts; ++r)
    if (needed[r]) nb.ts_rows.push_back(r);
  Eigen::MatrixXd q(ts_x.rows(), static_cast<Eigen::Index>(nb.ts_rows.size()));
  std::vector<Eigen::Index> self(nb.ts_rows.size());
  for (std::size_t j = 0; j < nb.ts_rows.size(); ++j) {
    q.col(static_cast<Eigen::Index>(j)) = ts_x.col(static_cast<Eigen::Index>(nb.ts_rows[j]));
    self[j] = ref_of_ts[nb.ts_rows[j]];
  }
  nb.ts = nearest_neighbours(ref, q, k_max, self);
  nb.ref = std::move(ref);
  nb.ts_q = std::move(q);
  Eigen::MatrixXd qs(ss_x.rows(), static_cast<Eigen::Index>(d.ss_test.size()));
  for (std::size_t j = 0; j < d.ss_test.size(); ++j) qs.col(static_cast<Eigen::Index>(j)) = ss_x.col(static_cast<Eigen::Index>(d.ss_test[j]));
  if (qs.cols() > 0) nb.ss = nearest_neighbours(nb.ref, qs, k_max);
  else nb.ss.k = k_max;
  nb.ss_q = std::move(qs);
  return nb;
}

StaticFloor static_floor(const StaticFloorData& d, const StaticFloorNeighbours& nb, const std::vector<StaticEstimator>& estimators) {
  const Eigen::Index no = d.ts_target.rows();
  const std::size_t n_out = static_cast<std::size_t>(no);
  if (estimators.empty()) throw std::invalid_argument("static_floor: no estimator given");
  const Eigen::Index dim = nb.ref.rows();
  for (const StaticEstimator& e : estimators) {
    if (e.k == 0 || e.k > nb.ts.k) throw std::invalid_argument("static_floor: k must be in 1.." + std::to_string(nb.ts.k));
    // A local fit needs more neighbours than parameters; refused rather than quietly replaced by the mean.
    if (e.local_linear && static_cast<Eigen::Index>(e.k) <= dim + 1)
      throw std::invalid_argument("static_floor: " + e.name() + ": a local linear fit in " + std::to_string(dim) +
                                  " inputs needs more than " + std::to_string(dim + 1) + " neighbours");
  }
  if (!nb.ts_rows.empty() && nb.ts_rows.back() >= static_cast<std::size_t>(d.ts_target.cols()))
    throw std::invalid_argument("static_floor: the neighbours' transient row " + std::to_string(nb.ts_rows.back()) +
                                " is beyond the target's " + std::to_string(d.ts_target.cols()) + " rows");
  if (d.ss_target.rows() != no || d.ts_reading.rows() != no || d.ss_reading.rows() != no || d.noise.size() != n_out ||
      (!d.filters.empty() && d.filters.size() != n_out) || d.ts_reading.cols() != d.ts_target.cols() ||
      d.ss_reading.cols() != d.ss_target.cols())
    throw std::invalid_argument("static_floor: outputs, readings and targets differ in size");
  // The reference columns' targets (ts_train, then ss_train).
  Eigen::MatrixXd t_ref(no, static_cast<Eigen::Index>(d.ts_train.size() + d.ss_train.size()));
  for (std::size_t c = 0; c < d.ts_train.size(); ++c) t_ref.col(static_cast<Eigen::Index>(c)) = d.ts_target.col(static_cast<Eigen::Index>(d.ts_train[c]));
  for (std::size_t c = 0; c < d.ss_train.size(); ++c)
    t_ref.col(static_cast<Eigen::Index>(d.ts_train.size() + c)) = d.ss_target.col(static_cast<Eigen::Index>(d.ss_train[c]));
  // The estimate at query j (inputs x) from its first k neighbours.
  auto estimate = [&](const Neighbours& n, std::size_t j, const Eigen::VectorXd& x, const StaticEstimator& e) {
    std::vector<Eigen::Index> cols;
    for (std::size_t m = 0; m < e.k; ++m)
      if (const Eigen::Index c = n.index[j * n.k + m]; c >= 0) cols.push_back(c);
    if (cols.empty()) return Eigen::VectorXd::Constant(no, std::numeric_limits<double>::quiet_NaN()).eval();
    Eigen::VectorXd mean = Eigen::VectorXd::Zero(no), lo = t_ref.col(cols[0]), hi = lo;
    for (Eigen::Index c : cols) {
      mean += t_ref.col(c);
      lo = lo.cwiseMin(t_ref.col(c));
      hi = hi.cwiseMax(t_ref.col(c));
    }
    mean /= static_cast<double>(cols.size());
    // The local fit with fewer than k neighbours found (a reference of at most dim + 1 columns): the mean.
    if (!e.local_linear || static_cast<Eigen::Index>(cols.size()) <= dim + 1) return mean;
    // Least squares of [1, r - x] beta = t over the neighbours; the value at x is beta_0.
    const Eigen::Index kk = static_cast<Eigen::Index>(cols.size());
    Eigen::MatrixXd A(kk, dim + 1), T(kk, no);
    for (Eigen::Index m = 0; m < kk; ++m) {
      A(m, 0) = 1.0;
      A.row(m).tail(dim) = (nb.ref.col(cols[static_cast<std::size_t>(m)]) - x).transpose();
      T.row(m) = t_ref.col(cols[static_cast<std::size_t>(m)]).transpose();
    }
    Eigen::MatrixXd G = A.transpose() * A;
    const double ridge = 1e-3 * std::max(1e-12, A.rightCols(dim).squaredNorm() / static_cast<double>(kk));
    G.diagonal().tail(dim).array() += ridge * static_cast<double>(kk);
    const Eigen::VectorXd b0 = G.ldlt().solve(A.transpose() * T).row(0).transpose();
    return b0.cwiseMax(lo).cwiseMin(hi).eval();
  };

  const std::size_t nt = d.ts_test.size(), ncol = nt + d.ss_test.size();
  StaticFloor out;
  out.test_reading.resize(no, static_cast<Eigen::Index>(ncol));
  Eigen::MatrixXd truth(no, static_cast<Eigen::Index>(ncol));
  std::vector<std::size_t> col_of_row(static_cast<std::size_t>(d.ts_target.cols()), 0);  // ts_rows position
  for (std::size_t j = 0; j < nb.ts_rows.size(); ++j) col_of_row[nb.ts_rows[j]] = j;
  for (std::size_t j = 0; j < ncol; ++j) {
    const Eigen::Index c = static_cast<Eigen::Index>(j);
    const bool ts = j < nt;
    const std::size_t r = ts ? d.ts_test[j] : d.ss_test[j - nt];
    out.test_reading.col(c) = (ts ? d.ts_reading : d.ss_reading).col(static_cast<Eigen::Index>(r));
    truth.col(c) = (ts ? d.ts_target : d.ss_target).col(static_cast<Eigen::Index>(r));
    out.test_distance.push_back(ts ? nb.ts.distance[col_of_row[r] * nb.ts.k] : nb.ss.distance[(j - nt) * nb.ss.k]);
  }
  const std::vector<double> one_bin{0, std::numeric_limits<double>::infinity()};
  const std::vector<std::optional<InjectedNoise>> no_noise(n_out);
  double best_sum = std::numeric_limits<double>::infinity();
  for (const StaticEstimator& e : estimators) {
    // The engine-out estimate of every needed transient row (the others are never read: NaN).
    Eigen::MatrixXd engine = Eigen::MatrixXd::Constant(no, d.ts_target.cols(), std::numeric_limits<double>::quiet_NaN());
    for (std::size_t j = 0; j < nb.ts_rows.size(); ++j) engine.col(static_cast<Eigen::Index>(nb.ts_rows[j])) = estimate(nb.ts, j, nb.ts_q.col(static_cast<Eigen::Index>(j)), e);
    const Eigen::MatrixXd lagged = d.filters.empty() ? engine : apply_lag(engine, d.filters, d.segments);
    Eigen::MatrixXd pred(no, static_cast<Eigen::Index>(ncol)), pred_engine(no, static_cast<Eigen::Index>(ncol));
    for (std::size_t j = 0; j < ncol; ++j) {
      const Eigen::Index c = static_cast<Eigen::Index>(j);
      if (j < nt) {
        pred.col(c) = lagged.col(static_cast<Eigen::Index>(d.ts_test[j]));
        pred_engine.col(c) = engine.col(static_cast<Eigen::Index>(d.ts_test[j]));
      } else {
        pred.col(c) = pred_engine.col(c) = estimate(nb.ss, j - nt, nb.ss_q.col(static_cast<Eigen::Index>(j - nt)), e);
      }
    }
    StaticFloorFigures f;
    f.estimator = e;
    f.reading = error_by_distance(out.test_distance, out.test_reading, pred, nt, d.noise, one_bin)[0];
    f.mae_truth = error_by_distance(out.test_distance, truth, pred_engine, nt, no_noise, one_bin)[0].mae;
    if (const double s = f.ratio_sum(); s < best_sum) {
      best_sum = s;
      out.best = out.by_k.size();
      out.best_prediction = pred;
    }
    out.by_k.push_back(std::move(f));
  }
  if (out.best_prediction.size() == 0) out.best_prediction = Eigen::MatrixXd::Constant(no, static_cast<Eigen::Index>(ncol), 0.0);
  return out;
}

namespace {

// names x rows of a table, each row z-scored by (mean, sd).
Eigen::MatrixXd zscored(const TrainConfig& cfg, const csv::Table& t, const std::vector<std::string>& names,
                        const std::vector<double>& mean, const std::vector<double>& sd) {
  Eigen::MatrixXd m(static_cast<Eigen::Index>(names.size()), static_cast<Eigen::Index>(t.rows()));
  for (std::size_t k = 0; k < names.size(); ++k) {
    const std::vector<double>& v = dataset_column(t, names[k], cfg);
    for (std::size_t r = 0; r < v.size(); ++r) m(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(r)) = (v[r] - mean[k]) / sd[k];
  }
  return m;
}

Eigen::MatrixXd outputs_of(const TrainConfig& cfg, const csv::Table& t) {
  Eigen::MatrixXd m(static_cast<Eigen::Index>(cfg.outputs.size()), static_cast<Eigen::Index>(t.rows()));
  for (std::size_t o = 0; o < cfg.outputs.size(); ++o) {
    const std::vector<double>& v = dataset_column(t, cfg.outputs[o], cfg);
    for (std::size_t r = 0; r < v.size(); ++r) m(static_cast<Eigen::Index>(o), static_cast<Eigen::Index>(r)) = v[r];
  }
  return m;
}

// One input set of the section.
struct InputSet {
  std::string label;
  Eigen::MatrixXd ts, ss;  // z-scored, inputs x rows
};

// The z-score of an added input from the training rows of both files.
std::pair<double, double> training_stats(const TrainConfig& cfg, const csv::Table& ts, const csv::Table& ss, const std::string& name,
                                         const StaticFloorData& d) {
  const std::vector<double>&a = dataset_column(ts, name, cfg), &b = dataset_column(ss, name, cfg);
  double s = 0, s2 = 0;
  std::size_t n = 0;
  for (std::size_t r : d.ts_train) s += a[r], s2 += a[r] * a[r], ++n;
  for (std::size_t r : d.ss_train) s += b[r], s2 += b[r] * b[r], ++n;
  const double m = s / static_cast<double>(n), var = std::max(0.0, s2 / static_cast<double>(n) - m * m);
  return {m, var > 0 ? std::sqrt(var) : 1.0};
}

}  // namespace

std::string static_floor_section(const TrainConfig& cfg, const PreparedData& p, const nn::NetworkWeights& w,
                                 nn::MlpInference& inf, const Eigen::MatrixXd& net_reading,
                                 const std::filesystem::path& ts_truth_path, const std::filesystem::path& ss_truth_path,
                                 std::ostream& log) {
  const std::string title = "## Static-map floor\n\n";
  for (const auto& f : {ts_truth_path, ss_truth_path})
    if (!std::filesystem::exists(f))
      return title + "Not measured: the noise-free truth `" + f.generic_string() +
             "` is not there (`dieselmpc dyno --truth` writes it beside each dataset; or give --truth-transient / "
             "--truth-steady). The estimator averages the truth of the nearest training rows, so it needs both files.\n";
  const auto t0 = std::chrono::steady_clock::now();
  const std::size_t no = cfg.outputs.size();
  const csv::Table ts = csv::read_csv(cfg.transient_csv), ss = csv::read_csv(cfg.steady_csv);
  const csv::Table tt = csv::read_csv(ts_truth_path), st = csv::read_csv(ss_truth_path);
  if (tt.rows() != ts.rows() || st.rows() != ss.rows())
    throw std::runtime_error((tt.rows() != ts.rows() ? tt.source : st.source) + ": " +
                             std::to_string(tt.rows() != ts.rows() ? tt.rows() : st.rows()) + " rows, but its dataset " +
                             (tt.rows() != ts.rows() ? ts.source : ss.source) + " has " +
                             std::to_string(tt.rows() != ts.rows() ? ts.rows() : ss.rows()) +
                             ": the truth must be of the same run (`dieselmpc dyno --truth`)");
  auto [weight_inputs, mean, sd] = input_normalisation(w);
  if (weight_inputs != p.res.inputs) throw std::invalid_argument("static_floor_section: the weights' inputs are not the split's");
  // The static maps are of the measured inputs; a network with memory also sees their lags (the last inputs), which
  // no static map has.
  const bool memory = !p.memory.empty();
  const std::vector<std::string> inputs(p.res.inputs.begin(), p.res.inputs.begin() + static_cast<std::ptrdiff_t>(p.n_measured_inputs()));
  mean.resize(inputs.size());
  sd.resize(inputs.size());
  StaticFloorData d;
  d.ts_target = outputs_of(cfg, tt);
  d.ss_target = outputs_of(cfg, st);
  d.ts_reading = outputs_of(cfg, ts);
  d.ss_reading = outputs_of(cfg, ss);
  d.ts_train = p.train_rows_transient;
  d.ts_test = p.test_rows_transient;
  d.ss_test = p.test_rows_steady;
  d.ss_train = p.train_rows_steady;
  d.segments = p.ts_segments;  // with the lag (filters) only
  d.filters = p.filters;
  for (const auto& o : cfg.outputs) d.noise.push_back(injected_noise(cfg.transient_csv, o));

  std::vector<InputSet> sets;
  std::vector<std::string> skipped;
  sets.push_back({"measured " + std::to_string(inputs.size()) + " inputs (what the network sees" +
                      (memory ? ", besides their lags)" : ")"),
                  zscored(cfg, ts, inputs, mean, sd),
                  zscored(cfg, ss, inputs, mean, sd)});
  sets.push_back({"noise-free " + std::to_string(inputs.size()) + " inputs (truth files)", zscored(cfg, tt, inputs, mean, sd),
                  zscored(cfg, st, inputs, mean, sd)});
  const std::string extra = "chi_egr";
  for (int measured = 0; measured < 2; ++measured) {
    const csv::Table &a = measured ? ts : tt, &b = measured ? ss : st;
    const std::string label = measured ? "measured inputs + measured " + extra : "noise-free inputs + the truth's " + extra;
    const std::string extra_column = column_name(cfg, extra);
    if (!a.find(extra_column) || !b.find(extra_column)) {
      skipped.push_back(label + " (no column '" + extra_column + "' in " + (a.find(extra_column) ? b.source : a.source) + ")");
      continue;
    }
    std::vector<std::string> names = inputs;
    names.push_back(extra);
    std::vector<double> m = mean, s = sd;
    const auto [em, es] = training_stats(cfg, a, b, extra, d);
    m.push_back(em);
    s.push_back(es);
    sets.push_back({label, zscored(cfg, a, names, m, s), zscored(cfg, b, names, m, s)});
  }

  std::vector<StaticEstimator> ks;
  for (std::size_t k : {1, 2, 4, 8, 16, 32}) ks.push_back({k, false});
  for (std::size_t k : {24, 48, 96}) ks.push_back({k, true});
  const std::size_t k_max = 96;
  std::vector<StaticFloor> floors;
  StaticFloorNeighbours measured_nb;
  for (std::size_t i = 0; i < sets.size(); ++i) {
    StaticFloorNeighbours nb = static_floor_neighbours(d, sets[i].ts, sets[i].ss, k_max);
    floors.push_back(static_floor(d, nb, ks));
    if (i == 0) measured_nb = std::move(nb);
  }
  const double knn_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  // The estimator's own error on a target that IS a static function of the measured inputs, on the same rows and
  // neighbours: the network's output (its readings noise-free, through the same lag). A network with memory is not
  // such a function, so then there is no check.
  std::optional<StaticFloor> bias_floor;
  if (!memory) {
    StaticFloorData bias = d;
    bias.ts_target = predict_columns(p.Xts_all, inf);
    Eigen::MatrixXd ss_x(static_cast<Eigen::Index>(inputs.size()), static_cast<Eigen::Index>(ss.rows()));
    for (std::size_t k = 0; k < inputs.size(); ++k) {
      const std::vector<double>& v = dataset_column(ss, inputs[k], cfg);
      for (std::size_t r = 0; r < v.size(); ++r) ss_x(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(r)) = v[r];
    }
    bias.ss_target = predict_columns(ss_x, inf);
    bias.ts_reading = d.filters.empty() ? bias.ts_target : apply_lag(bias.ts_target, d.filters, d.segments);
    bias.ss_reading = bias.ss_target;
    bias_floor = static_floor(bias, measured_nb, ks);
  } else {
    skipped.push_back("the estimator check (the network has memory: its output is not a static function of the measured "
                      "inputs, so it is no target whose static floor is known to be 0)");
  }
  const double total_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  // The network's own cells on the same test columns.
  StaticFloorFigures net;
  {
    const StaticFloor& f0 = floors[0];
    const std::vector<double> one_bin{0, std::numeric_limits<double>::infinity()};
    net.reading = error_by_distance(f0.test_distance, f0.test_reading, net_reading, d.ts_test.size(), d.noise, one_bin)[0];
    Eigen::MatrixXd truth(static_cast<Eigen::Index>(no), f0.test_reading.cols());
    for (Eigen::Index j = 0; j < truth.cols(); ++j) {
      const std::size_t jj = static_cast<std::size_t>(j);
      truth.col(j) = jj < d.ts_test.size() ? d.ts_target.col(static_cast<Eigen::Index>(d.ts_test[jj]))
                                           : d.ss_target.col(static_cast<Eigen::Index>(d.ss_test[jj - d.ts_test.size()]));
    }
    net.mae_truth = error_by_distance(f0.test_distance, truth, engine_predictions(p, inf), d.ts_test.size(),
                                      std::vector<std::optional<InjectedNoise>>(no), one_bin)[0].mae;
  }

  std::vector<std::string> units;
  for (std::size_t o = 0; o < no; ++o) units.push_back(p.unit[cfg.candidates.size() + o]);
  std::ostringstream md;
  md << title
     << "What the best static map of a set of inputs could score on this split, estimated without a network "
        "(docs/emissionsnn.md, \"Session 11: the static-map floor\"): every row the test cells need gets, as its "
        "engine-out estimate, the mean noise-free truth (`" << ts_truth_path.generic_string() << "`, `" << ss_truth_path.generic_string()
     << "`) of its k nearest training rows (" << d.ts_train.size() << " transient, " << d.ss_train.size()
     << " steady-state; a training row never counts itself) in z-scored input space (the network's normalisation; chi_egr by "
        "its training rows' mean and sd). The cells are then computed as the network's: "
     << (d.filters.empty() ? std::string("each transient reading against its row's estimate")
                           : "each transient reading against the estimates of its lag window through the analysers' taps (" +
                                 describe_lag(cfg.outputs, p.lags, p.filters) + ")")
     << ", each steady-state mean against its estimate; MAE and, in brackets, its multiple of the raw-sample noise floor "
        "sqrt(2/pi) * mean(sd). \"Against the truth\": the engine-out estimate against the truth of the same rows (no lag). "
        "The estimator shown is the one (of the means of 1-32 and the local fits over 24-96 neighbours) with the smallest "
        "sum of the four multiples (the static map's most favourable case; all of them below). kNN over-states the floor where the data are sparse: the estimator's own error is measured on the last "
        "row, where the target is the network's output, an exact static function of the measured inputs.\n\n";
  md << "| inputs | estimator (k nearest) |";
  for (const char* sub : {"transient", "steady state"})
    for (std::size_t o = 0; o < no; ++o) md << ' ' << sub << ' ' << cfg.outputs[o] << " [" << units[o] << "] |";
  for (const char* sub : {"transient", "steady state"})
    for (std::size_t o = 0; o < no; ++o) md << " against the truth: " << sub << ' ' << cfg.outputs[o] << " |";
  md << "\n|---|---:|";
  for (std::size_t c = 0; c < 4 * no; ++c) md << "---:|";
  md << '\n';
  auto row = [&](const std::string& label, const std::string& k, const StaticFloorFigures& f) {
    md << "| " << label << " | " << k << " |";
    for (int sub = 0; sub < 2; ++sub)
      for (std::size_t o = 0; o < no; ++o) md << ' ' << mae_cell(f.reading.mae[sub][o], f.reading.floor[sub][o]) << " |";
    for (int sub = 0; sub < 2; ++sub)
      for (std::size_t o = 0; o < no; ++o) md << ' ' << (std::isfinite(f.mae_truth[sub][o]) ? text::general(f.mae_truth[sub][o], 3) : "-") << " |";
    md << '\n';
  };
  row("the network (these weights, its test-split cells)", "-", net);
  for (std::size_t i = 0; i < sets.size(); ++i) row("static map of the " + sets[i].label, ks[floors[i].best].name(), floors[i].by_k[floors[i].best]);
  if (bias_floor)
    row("estimator check: its own error on the network's output as the target (measured inputs, noise-free readings; "
        "its \"against the truth\" cells: against that output)",
        ks[floors[0].best].name(), bias_floor->by_k[floors[0].best]);
  md << '\n';
  if (!skipped.empty()) {
    md << "Not measured:";
    for (const auto& s : skipped) md << ' ' << s << ';';
    md << "\n\n";
  }
  md << "### Against k\n\nMultiples of the raw-sample noise floor, and the transient engine-out error against the truth.\n\n| inputs | estimator (k nearest) |";
  for (const char* sub : {"transient", "steady state"})
    for (std::size_t o = 0; o < no; ++o) md << ' ' << sub << ' ' << cfg.outputs[o] << " |";
  for (std::size_t o = 0; o < no; ++o) md << " transient " << cfg.outputs[o] << " against the truth [" << units[o] << "] |";
  md << "\n|---|---:|";
  for (std::size_t c = 0; c < 3 * no; ++c) md << "---:|";
  md << '\n';
  auto k_rows = [&](const std::string& label, const StaticFloor& f) {
    for (const StaticFloorFigures& fk : f.by_k) {
      md << "| " << label << " | " << fk.estimator.name() << " |";
      for (int sub = 0; sub < 2; ++sub)
        for (std::size_t o = 0; o < no; ++o) {
          const double r = fk.ratio(sub, o);
          md << ' ' << (std::isfinite(r) ? text::fixed(r, 2) + "x" : std::string("-")) << " |";
        }
      for (std::size_t o = 0; o < no; ++o) md << ' ' << text::general(fk.mae_truth[0][o], 3) << " |";
      md << '\n';
    }
  };
  for (std::size_t i = 0; i < sets.size(); ++i) k_rows(sets[i].label, floors[i]);
  if (bias_floor) k_rows("estimator check (the network's output as the target, also in \"against the truth\")", *bias_floor);
  md << "\n### Against the distance to the nearest training row\n\nThe static map of the " << sets[0].label << " ("
     << ks[floors[0].best].name() << ")"
     << ", the test rows binned by their distance to the nearest training row (the same bins as \"Test error by distance "
        "to the training data\"; there, the network's), against the readings.\n\n"
     << distance_bins_table(error_by_distance(floors[0].test_distance, floors[0].test_reading, floors[0].best_prediction,
                                              d.ts_test.size(), d.noise, {0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0, std::numeric_limits<double>::infinity()}),
                            cfg.outputs, units)
     << "\nComputed in " << text::fixed(total_s, 1) << " s wall (the nearest neighbours of " << sets.size() << " input sets: "
     << text::fixed(knn_s, 1) << " s; " << measured_nb.ts_rows.size() << " transient and " << d.ss_test.size()
     << " steady-state rows estimated per set).\n";
  log << "train: static-map floor: " << sets.size() << " input sets in " << text::fixed(total_s, 1) << " s wall\n";
  return md.str();
}

}  // namespace dieselmpc::train

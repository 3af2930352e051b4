#include "dieselmpc/train/analyser_lag.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <limits>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "dieselmpc/text/number.hpp"

namespace dieselmpc::train {
namespace {

// The header block (lines starting with '#', up to the names row).
std::vector<std::string> header_lines(const std::filesystem::path& dataset) {
  std::ifstream in(dataset);
  if (!in) throw std::runtime_error(dataset.string() + ": cannot be read");
  std::vector<std::string> out;
  std::string line;
  while (std::getline(in, line) && !line.empty() && line[0] == '#') out.push_back(line);
  return out;
}

// The number after `key` in `line` (e.g. "delay " -> 0.2 in "...; delay 0.2 s, ...").
std::optional<double> number_after(const std::string& line, const std::string& key) {
  const std::size_t at = line.find(key);
  if (at == std::string::npos) return std::nullopt;
  std::istringstream f(line.substr(at + key.size()));
  double v = 0;
  if (!(f >> v) || !std::isfinite(v)) return std::nullopt;
  return v;
}

std::string trim(std::string s) {
  while (!s.empty() && s.front() == ' ') s.erase(s.begin());
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

// 1 - (1 - exp(-x)) / x, the weight of a linear input's end value over an interval of x time constants
// (AnalyserDynamics::lag_over's form); its series for small x, 1 for x = infinity (no lag).
double ramp_weight(double x) {
  if (!std::isfinite(x)) return 1.0;
  if (x < 1e-4) return x * (0.5 - x * (1.0 / 6.0 - x / 24.0));
  return 1.0 + std::expm1(-x) / x;
}

}  // namespace

std::optional<AnalyserLag> analyser_lag(const std::filesystem::path& dataset, const std::string& output) {
  const std::vector<std::string> lines = header_lines(dataset);
  const std::string key = "# sensor " + output + " [";
  std::optional<AnalyserLag> lag;
  for (const auto& line : lines) {
    if (line.rfind(key, 0) != 0) continue;
    const auto delay = number_after(line, "; delay "), tau = number_after(line, ", lag ");
    if (!delay || !tau || *delay < 0 || *tau < 0)
      throw std::runtime_error(dataset.string() + ": cannot read the delay and lag of '" + output + "' from: " + line);
    lag = AnalyserLag{*delay, *tau, 0.0};
  }
  if (!lag) return lag;
  for (const auto& line : lines) {
    if (line.rfind("# alignment:", 0) != 0) continue;
    const std::size_t colon = line.find("sample period:");
    if (colon == std::string::npos) break;  // "alignment: none ..."
    std::string list = line.substr(colon + 14);
    list = list.substr(0, list.find(';'));
    std::istringstream items(list);
    std::string item;
    while (std::getline(items, item, ',')) {
      // "soot and soot_mg_m3 0.2 s": the names, then the shift and its unit.
      item = trim(item);
      const std::size_t unit = item.rfind(' ');
      const std::size_t num = unit == std::string::npos ? std::string::npos : item.rfind(' ', unit - 1);
      if (num == std::string::npos || item.substr(unit + 1) != "s")
        throw std::runtime_error(dataset.string() + ": cannot read the alignment item '" + item + "' of: " + line);
      const std::string names = " and " + item.substr(0, num) + " and ";
      if (names.find(" and " + output + " and ") == std::string::npos) continue;
      const auto shift = number_after(item.substr(num), " ");
      if (!shift || *shift < 0) throw std::runtime_error(dataset.string() + ": cannot read the shift of '" + output + "' from: " + line);
      lag->shift_s = *shift;
    }
  }
  return lag;
}

LagFilter lag_filter(const AnalyserLag& a, double h, double tail) {
  if (!(h > 0) || !(tail > 0 && tail < 1) || !(a.time_constant_s >= 0))
    throw std::invalid_argument("lag_filter: need a positive sample period, 0 < tail < 1 and a lag >= 0");
  const double tau = a.time_constant_s;
  const double lead = a.shift_s - a.delay_s;  // the aligned reading of row i is y(t_i + lead)
  const double qf = std::floor(lead / h + 1e-9);
  double r = lead - qf * h;
  if (r < 1e-9 * h) r = 0;
  const int q = static_cast<int>(qf);
  // Over one full sample: y_{k+1} = a y_k + b0 e_k + b1 e_{k+1}; so y_q = sum_m w_m e_{q-m}, w_0 = b1,
  // w_m = a^(m-1) (b0 + a b1).
  const double a_h = tau > 0 ? std::exp(-h / tau) : 0.0;
  const double b1 = ramp_weight(tau > 0 ? h / tau : std::numeric_limits<double>::infinity());
  const double b0 = (1.0 - a_h) - b1;
  std::vector<double> w;
  double sum = 0;
  for (std::size_t m = 0; sum < 1.0 - tail && m < 100000; ++m) {
    const double wm = m == 0 ? b1 : std::pow(a_h, static_cast<double>(m - 1)) * (b0 + a_h * b1);
    w.push_back(wm);
    sum += wm;
  }
  LagFilter f;
  if (r == 0) {
    f.future = q;
    f.taps = w;
  } else {
    // The rest r of a sample past t_q: y(T) = a_r y_q + (1 - a_r) e_q + rho_r (e(T) - e_q), e(T) on the line
    // from e_q to e_{q+1}.
    const double a_r = tau > 0 ? std::exp(-r / tau) : 0.0;
    const double rho = ramp_weight(tau > 0 ? r / tau : std::numeric_limits<double>::infinity()) * (r / h);
    f.future = q + 1;
    f.taps.push_back(rho);
    for (std::size_t m = 0; m < w.size(); ++m) f.taps.push_back(a_r * w[m] + (m == 0 ? (1.0 - a_r) - rho : 0.0));
  }
  double total = 0;
  for (double t : f.taps) total += t;
  f.taps.back() += 1.0 - total;  // the truncated tail: the signal held before the window
  return f;
}

Segments transient_segments(const std::filesystem::path& dataset, const std::vector<double>& time) {
  const std::size_t n = time.size();
  std::vector<std::size_t> starts{0};
  for (const auto& line : header_lines(dataset)) {
    if (line.rfind("# closed loop:", 0) != 0) continue;
    const auto from = number_after(line, "from t = "), count = number_after(line, " s, "), len = number_after(line, " segments of ");
    if (!from || !count || !len || *count < 1 || *len <= 0 || n < 2)
      throw std::runtime_error(dataset.string() + ": cannot read the closed-loop segments from: " + line);
    const double h = time[1] - time[0];
    for (int k = 0; k < static_cast<int>(*count); ++k) {
      const double t = *from + k * (*len + h);
      const auto it = std::lower_bound(time.begin(), time.end(), t - 0.5 * h);
      if (it == time.end() || std::abs(*it - t) > 0.5 * h)
        throw std::runtime_error(dataset.string() + ": no sample at the closed-loop segment start t = " + text::general(t) + " s");
      const std::size_t row = static_cast<std::size_t>(it - time.begin());
      if (row > starts.back()) starts.push_back(row);
    }
  }
  Segments s;
  s.first.resize(n);
  s.last.resize(n);
  for (std::size_t k = 0; k < starts.size(); ++k) {
    const std::size_t end = k + 1 < starts.size() ? starts[k + 1] : n;
    for (std::size_t i = starts[k]; i < end; ++i) {
      s.first[i] = starts[k];
      s.last[i] = end - 1;
    }
  }
  return s;
}

Eigen::MatrixXd apply_lag(const Eigen::MatrixXd& engine, const std::vector<LagFilter>& filters, const Segments& seg) {
  const Eigen::Index n = engine.cols();
  if (static_cast<std::size_t>(engine.rows()) != filters.size() || seg.first.size() != static_cast<std::size_t>(n))
    throw std::invalid_argument("apply_lag: sizes differ");
  Eigen::MatrixXd out(engine.rows(), n);
  for (Eigen::Index o = 0; o < engine.rows(); ++o) {
    const LagFilter& f = filters[static_cast<std::size_t>(o)];
    for (Eigen::Index i = 0; i < n; ++i) {
      const long lo = static_cast<long>(seg.first[static_cast<std::size_t>(i)]), hi = static_cast<long>(seg.last[static_cast<std::size_t>(i)]);
      double v = 0;
      for (std::size_t k = 0; k < f.taps.size(); ++k)
        v += f.taps[k] * engine(o, std::clamp(static_cast<long>(i) + f.future - static_cast<long>(k), lo, hi));
      out(o, i) = v;
    }
  }
  return out;
}

std::string describe_lag(const std::vector<std::string>& outputs, const std::vector<AnalyserLag>& lags,
                         const std::vector<LagFilter>& filters) {
  std::string s;
  for (std::size_t o = 0; o < outputs.size(); ++o) {
    const AnalyserLag& a = lags[o];
    s += (s.empty() ? "" : "; ") + outputs[o] + " delay " + text::general(a.delay_s) + " s lag " +
         text::general(a.time_constant_s) + " s aligned " + text::general(a.shift_s) + " s earlier: " +
         std::to_string(filters[o].taps.size()) + " taps, " + std::to_string(filters[o].future) + " ahead";
  }
  return s;
}

std::vector<EpochStats> train_lagged(Mlp& net, const LaggedTransient& ts, const Eigen::MatrixXf& Xs, const Eigen::MatrixXf& Ys,
                                     const Eigen::MatrixXf& Xvs, const Eigen::MatrixXf& Yvs, const TrainOptions& opts,
                                     const ProgressFn& progress) {
  const std::size_t n = static_cast<std::size_t>(ts.X.cols()), no = net.outputs();
  if (ts.train_rows.empty()) throw std::invalid_argument("train_lagged: no transient training rows");
  if (static_cast<std::size_t>(ts.Y.cols()) != n || ts.segments.first.size() != n || ts.filters.size() != no ||
      static_cast<std::size_t>(ts.X.rows()) != net.inputs() || static_cast<std::size_t>(ts.Y.rows()) != no ||
      Xs.cols() != Ys.cols() || Xvs.cols() != Yvs.cols() || (Xs.cols() > 0 && Xs.rows() != ts.X.rows()))
    throw std::invalid_argument("train_lagged: data dimensions do not match the network or each other");
  if (ts.block_rows == 0) throw std::invalid_argument("train_lagged: block size must be positive");
  if (!(ts.static_weight >= 0) || !std::isfinite(ts.static_weight))
    throw std::invalid_argument("train_lagged: the unlagged comparison's weight must be finite and >= 0");
  const float w_static = static_cast<float>(ts.static_weight);
  long max_past = 0, max_future = 0;
  for (const auto& f : ts.filters) {
    max_past = std::max(max_past, f.past());
    max_future = std::max(max_future, static_cast<long>(f.future));
  }
  // Blocks of consecutive rows inside each segment, each with its training rows.
  struct Block {
    std::size_t begin, end;  // [begin, end)
    std::vector<std::size_t> loss_rows;
  };
  std::vector<char> is_train(n, 0);
  for (std::size_t i : ts.train_rows) is_train.at(i) = 1;
  std::vector<Block> blocks;
  for (std::size_t s = 0; s < n; s = ts.segments.last[s] + 1)
    for (std::size_t b = s; b <= ts.segments.last[s]; b += ts.block_rows) {
      Block blk{b, std::min(b + ts.block_rows, ts.segments.last[s] + 1), {}};
      for (std::size_t i = blk.begin; i < blk.end; ++i)
        if (is_train[i]) blk.loss_rows.push_back(i);
      if (!blk.loss_rows.empty()) blocks.push_back(std::move(blk));
    }

  Rng shuffle_rng(opts.seed, RngStream::Shuffle);
  MinibatchStep minibatch_step(net, opts);
  Workspace ws;
  Eigen::MatrixXf xb, dY;
  std::vector<std::size_t> block_order(blocks.size()), static_order(static_cast<std::size_t>(Xs.cols()));
  for (std::size_t i = 0; i < block_order.size(); ++i) block_order[i] = i;
  for (std::size_t i = 0; i < static_order.size(); ++i) static_order[i] = i;

  // Validation: the lagged prediction of every transient row, at the validation rows, and the static rows.
  auto validation_loss = [&]() {
    const std::size_t nv = ts.val_rows.size() + static_cast<std::size_t>(Xvs.cols());
    if (nv == 0) return std::numeric_limits<double>::quiet_NaN();
    double sq = 0;
    if (!ts.val_rows.empty()) {
      const Eigen::MatrixXd lagged = apply_lag(predict(net, ts.X).cast<double>(), ts.filters, ts.segments);
      for (std::size_t i : ts.val_rows)
        for (std::size_t o = 0; o < no; ++o) {
          const double r = lagged(o, i) - ts.Y(o, i);
          sq += r * r;
        }
    }
    if (Xvs.cols() > 0) sq += static_cast<double>((predict(net, Xvs) - Yvs).squaredNorm());
    return sq / static_cast<double>(nv * no);
  };

  std::vector<EpochStats> history;
  for (std::size_t epoch = 0; epoch < opts.epochs; ++epoch) {
    const auto t0 = std::chrono::steady_clock::now();
    const float lr = step_lr(opts.lr, epoch, opts.lr_step, opts.lr_gamma);
    shuffle_rng.shuffle(block_order);
    shuffle_rng.shuffle(static_order);
    double loss_sum = 0, rows_sum = 0;
    const std::size_t steps = blocks.size();
    for (std::size_t step = 0; step < steps; ++step) {
      const Block& blk = blocks[block_order[step]];
      const std::size_t s0 = step * static_order.size() / steps, s1 = (step + 1) * static_order.size() / steps;
      const long lo_seg = static_cast<long>(ts.segments.first[blk.begin]), hi_seg = static_cast<long>(ts.segments.last[blk.begin]);
      const long c0 = std::max(lo_seg, static_cast<long>(blk.begin) - max_past);
      const long c1 = std::min(hi_seg, static_cast<long>(blk.end) - 1 + max_future);
      const Eigen::Index nt = c1 - c0 + 1, ns = static_cast<Eigen::Index>(s1 - s0);
      xb.resize(ts.X.rows(), nt + ns);
      xb.leftCols(nt) = ts.X.middleCols(c0, nt);
      for (Eigen::Index j = 0; j < ns; ++j) xb.col(nt + j) = Xs.col(static_cast<Eigen::Index>(static_order[s0 + static_cast<std::size_t>(j)]));
      const Eigen::MatrixXf& pred = forward(net, xb, ws);
      dY.setZero(static_cast<Eigen::Index>(no), nt + ns);
      const double rows = static_cast<double>(blk.loss_rows.size()) + static_cast<double>(ns);
      const float scale = static_cast<float>(2.0 / (rows * static_cast<double>(no)));
      double sq = 0;
      for (std::size_t i : blk.loss_rows)
        for (std::size_t o = 0; o < no; ++o) {
          const LagFilter& f = ts.filters[o];
          const Eigen::Index oi = static_cast<Eigen::Index>(o);
          float yhat = 0;
          for (std::size_t k = 0; k < f.taps.size(); ++k)
            yhat += static_cast<float>(f.taps[k]) *
                    pred(oi, std::clamp(static_cast<long>(i) + f.future - static_cast<long>(k), lo_seg, hi_seg) - c0);
          const float r = yhat - ts.Y(oi, static_cast<Eigen::Index>(i));
          sq += static_cast<double>(r) * r;
          for (std::size_t k = 0; k < f.taps.size(); ++k)
            dY(oi, std::clamp(static_cast<long>(i) + f.future - static_cast<long>(k), lo_seg, hi_seg) - c0) +=
                scale * r * static_cast<float>(f.taps[k]);
          if (w_static > 0) {
            const float rs = pred(oi, static_cast<long>(i) - c0) - ts.Y(oi, static_cast<Eigen::Index>(i));
            sq += static_cast<double>(w_static) * rs * rs;
            dY(oi, static_cast<long>(i) - c0) += scale * w_static * rs;
          }
        }
      for (Eigen::Index j = 0; j < ns; ++j)
        for (std::size_t o = 0; o < no; ++o) {
          const Eigen::Index oi = static_cast<Eigen::Index>(o);
          const float r = pred(oi, nt + j) - Ys(oi, static_cast<Eigen::Index>(static_order[s0 + static_cast<std::size_t>(j)]));
          sq += static_cast<double>(r) * r;
          dY(oi, nt + j) = scale * r;
        }
      const double loss = sq / (rows * static_cast<double>(no));
      minibatch_step(net, xb, dY, ws, loss, epoch, lr);
      loss_sum += loss * rows;
      rows_sum += rows;
    }
    EpochStats st;
    st.epoch = epoch + 1;
    st.lr = lr;
    st.train_loss = loss_sum / rows_sum;
    st.val_loss = validation_loss();
    st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    history.push_back(st);
    if (progress) progress(st);
  }
  return history;
}

}  // namespace dieselmpc::train

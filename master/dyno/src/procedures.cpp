#include "dieselmpc/dyno/procedures.hpp"
#include "dieselmpc/system/ssp.hpp"
#include "dieselmpc/text/number.hpp"
#include "dieselmpc/signals/signals.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <exception>
#include <mutex>
#include <stdexcept>
#include <thread>

namespace dieselmpc::dyno {

namespace {
constexpr std::uint64_t kSiteStream = 0x73697465ULL;
constexpr std::uint64_t kTransientStream = 0x7472616eULL;

std::size_t reading_index(const SensorSettings& s, const std::string& column) {
  for (std::size_t i = 0; i < s.channels.size(); ++i)
    if (s.channels[i].column == column) return i;
  if (column == signals::NOx) return s.channels.size();
  if (column == signals::soot) return s.channels.size() + 1;
  throw std::invalid_argument("dyno: no channel '" + column + "'");
}

// Least-squares slope of y over equally spaced samples (spacing dt).
double slope(const std::vector<double>& y, std::size_t head, double dt) {
  const std::size_t n = y.size();
  double tm = 0, ym = 0;
  for (std::size_t i = 0; i < n; ++i) {
    tm += static_cast<double>(i);
    ym += y[(head + i) % n];
  }
  tm /= n;
  ym /= n;
  double sty = 0, stt = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double dt_i = static_cast<double>(i) - tm;
    sty += dt_i * (y[(head + i) % n] - ym);
    stt += dt_i * dt_i;
  }
  return sty / stt / dt;
}

struct Stability {
  double ratio;  // max drift / allowed
  std::size_t worst;
};

class SiteRunner {
public:
  SiteRunner(const TestCell& cell, const SensorSettings& sensors, const SteadyStateSettings& s)
      : cell_(cell), sensors_(sensors), s_(s), sources_(chain_sources(sensors)), nc_(sensors.channels.size()) {
    for (const auto& c : stability_channels()) {
      stab_idx_.push_back(reading_index(sensors, c.column));
      stab_abs_.push_back(c.abs);
      stab_name_.push_back(c.column);
    }
    const double h = cell.config().step_s;
    every_ = std::max<std::uint64_t>(1, static_cast<std::uint64_t>(std::llround(1.0 / (s.sample_hz * h))));
    dt_sample_ = static_cast<double>(every_) * h;
    window_n_ = std::max<std::size_t>(3, static_cast<std::size_t>(std::llround(s.stability_window_s / dt_sample_)));
    avg_n_ = std::max<std::size_t>(1, static_cast<std::size_t>(std::llround(s.average_s / dt_sample_)));
  }

  void run(const std::vector<SteadyPoint>& pts, std::uint64_t seed, std::vector<SteadyResult>& results,
           std::vector<SteadyFailure>& failures, const std::function<void(const SteadyPoint&, const std::string*)>& done) {
    std::size_t k = 0;
    const double per_point = s_.ramp_s + s_.settle_max_s + s_.average_s + 2.0;
    while (k < pts.size()) {
      try {
        CellRun run(cell_, pts[k].cmd, per_point * static_cast<double>(pts.size() - k) + 1.0, sources_);
        MeasurementChain chain(sensors_, derive_seed(seed, kSiteStream, pts[k].index));
        {
          const auto& v = run.values();
          chain.initialize(run.time(), channel_part(v), v[nc_], v[nc_ + 1]);
        }
        for (bool first = true; k < pts.size(); ++k, first = false) {
          results.push_back(point(run, chain, pts[k], first));
          done(pts[k], nullptr);
        }
      } catch (const std::exception& e) {
        failures.push_back({pts[k], pts[k].label() + ": " + e.what()});
        done(pts[k], &failures.back().message);
        ++k;
      }
    }
  }

private:
  std::vector<double> channel_part(const std::vector<double>& v) const {
    return std::vector<double>(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(sensors_.channels.size()));
  }

  void advance(CellRun& run, MeasurementChain& chain) {
    run.step();
    const auto& v = run.values();
    chain.update(run.time(), channel_part(v), v[nc_], v[nc_ + 1]);
  }

  Stability stability(const std::vector<std::vector<double>>& win, std::size_t head) const {
    Stability st{0, 0};
    for (std::size_t c = 0; c < win.size(); ++c) {
      double mean = 0;
      for (double y : win[c]) mean += y;
      mean /= static_cast<double>(win[c].size());
      const double drift = std::fabs(slope(win[c], head, dt_sample_)) * s_.stability_window_s;
      const double ratio = drift / (s_.stability_rel * std::fabs(mean) + stab_abs_[c]);
      if (ratio > st.ratio) st = {ratio, c};
    }
    return st;
  }

  SteadyResult point(CellRun& run, MeasurementChain& chain, const SteadyPoint& p, bool first) {
    const double h = cell_.config().step_s;
    // 1. Ramp from the previous point's commands (the first point of a run starts there).
    if (!first) {
      const Command from = run.command();
      const auto n = static_cast<std::uint64_t>(std::max(1.0, std::round(s_.ramp_s / h)));
      for (std::uint64_t i = 1; i <= n; ++i) {
        const double f = static_cast<double>(i) / static_cast<double>(n);
        run.command() = {from.N_e_rpm + f * (p.cmd.N_e_rpm - from.N_e_rpm), from.w_inj_mg + f * (p.cmd.w_inj_mg - from.w_inj_mg),
                         from.u_egr_pct + f * (p.cmd.u_egr_pct - from.u_egr_pct),
                         from.u_vgt_pct + f * (p.cmd.u_vgt_pct - from.u_vgt_pct)};
        advance(run, chain);
      }
    }
    run.command() = p.cmd;
    // 2. Settle: hold until every stability channel drifts less than allowed over the window.
    const double t_hold = run.time();
    std::vector<std::vector<double>> win(stab_idx_.size(), std::vector<double>(window_n_, 0.0));
    std::size_t filled = 0, head = 0;
    Stability st{0, 0};
    for (std::uint64_t n = 1;; ++n) {
      advance(run, chain);
      if (n % every_ != 0) continue;
      const Reading r = chain.sample();
      for (std::size_t c = 0; c < stab_idx_.size(); ++c) win[c][head] = r.clean[stab_idx_[c]];
      head = (head + 1) % window_n_;
      filled = std::min(filled + 1, window_n_);
      const double held = run.time() - t_hold;
      if (filled == window_n_ && held >= s_.settle_min_s - 1e-9) {
        st = stability(win, head);
        if (st.ratio <= 1.0) break;
      }
      if (held >= s_.settle_max_s - 1e-9)
        throw std::runtime_error("not stable after " + text::general(s_.settle_max_s, 4) + " s: " + stab_name_[st.worst] +
                                 " drifts " + text::general(st.ratio, 4) + " times the allowed " + text::general(100 * s_.stability_rel, 4) +
                                 " % + abs over " + text::general(s_.stability_window_s, 4) + " s");
    }
    SteadyResult res;
    res.point = p;
    res.settle_s = run.time() - t_hold;
    res.stability = st.ratio;
    res.worst_channel = stab_name_[st.worst];
    // 3. Average the measured channels.
    const std::size_t m = chain.size();
    std::vector<double> sum(m, 0.0), sum2(m, 0.0), csum(m, 0.0);
    for (std::size_t got = 0; got < avg_n_;) {
      advance(run, chain);
      if (run.steps() % every_ != 0) continue;
      const Reading r = chain.sample();
      for (std::size_t i = 0; i < m; ++i) {
        sum[i] += r.measured[i];
        sum2[i] += r.measured[i] * r.measured[i];
        csum[i] += r.clean[i];
      }
      ++got;
    }
    const double n = static_cast<double>(avg_n_);
    res.mean.resize(m);
    res.sd.resize(m);
    res.clean_mean.resize(m);
    for (std::size_t i = 0; i < m; ++i) {
      res.mean[i] = sum[i] / n;
      res.clean_mean[i] = csum[i] / n;
      res.sd[i] = n > 1 ? std::sqrt(std::max(0.0, (sum2[i] - n * res.mean[i] * res.mean[i]) / (n - 1))) : 0.0;
    }
    return res;
  }

  const TestCell& cell_;
  const SensorSettings& sensors_;
  const SteadyStateSettings& s_;
  std::vector<std::string> sources_;
  std::size_t nc_;
  std::vector<std::size_t> stab_idx_;
  std::vector<double> stab_abs_;
  std::vector<std::string> stab_name_;
  std::uint64_t every_ = 10;
  double dt_sample_ = 0.1;
  std::size_t window_n_ = 50, avg_n_ = 300;
};
}  // namespace

std::vector<StabilityChannel> stability_channels() {
  return {{signals::p_im, 0.1}, {signals::p_em, 0.2}, {signals::maf, 0.1}, {signals::M_e, 1.0}, {signals::NOx, 1.0}, {signals::soot, 0.05}};
}

std::vector<std::string> chain_sources(const SensorSettings& s) {
  std::vector<std::string> v;
  for (const auto& c : s.channels) v.push_back(c.source);
  v.push_back(s.emissions.nox);
  v.push_back(s.emissions.soot_mg_m3);
  v.push_back(s.emissions.opacity);
  return v;
}

SteadyOutcome run_steady_state(const TestCell& cell, const std::vector<SteadyPoint>& points,
                               const SensorSettings& sensors, const SteadyStateSettings& s, std::uint64_t seed,
                               const std::function<void(const std::string&)>& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  if (!(s.ramp_s >= 0 && s.settle_min_s >= 0 && s.settle_max_s >= s.settle_min_s && s.average_s > 0 &&
        s.stability_window_s > 0 && s.sample_hz > 0))
    throw std::invalid_argument("steady state: need ramp, settle_min >= 0, settle_max >= settle_min, average, window, rate > 0");
  // Group by site, keeping the design order inside each.
  std::vector<std::vector<SteadyPoint>> sites;
  for (const auto& p : points) {
    if (sites.empty() || sites.back().front().site != p.site) sites.emplace_back();
    sites.back().push_back(p);
  }
  std::vector<std::vector<SteadyResult>> res(sites.size());
  std::vector<std::vector<SteadyFailure>> fail(sites.size());
  std::atomic<std::size_t> next{0};
  std::mutex mu;
  std::size_t done_points = 0;
  auto done = [&](const SteadyPoint& p, const std::string* err) {
    std::lock_guard<std::mutex> lock(mu);
    ++done_points;
    if (progress)
      progress("steady state " + std::to_string(done_points) + "/" + std::to_string(points.size()) + ": " +
               (err ? "FAILED " + *err : p.label()));
  };
  std::exception_ptr fatal;
  auto worker = [&] {
    try {
      SiteRunner runner(cell, sensors, s);
      for (std::size_t i; (i = next++) < sites.size();) runner.run(sites[i], seed, res[i], fail[i], done);
    } catch (...) {
      std::lock_guard<std::mutex> lock(mu);
      if (!fatal) fatal = std::current_exception();
    }
  };
  const unsigned nt = std::max(1u, std::min<unsigned>(s.threads, static_cast<unsigned>(sites.size())));
  std::vector<std::thread> pool;
  for (unsigned t = 1; t < nt; ++t) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  if (fatal) std::rethrow_exception(fatal);
  SteadyOutcome out;
  for (std::size_t i = 0; i < sites.size(); ++i) {
    for (auto& r : res[i]) out.results.push_back(std::move(r));
    for (auto& f : fail[i]) out.failures.push_back(std::move(f));
  }
  out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

void run_transient(const TestCell& cell, const TransientProgram& program, const SensorSettings& sensors,
                   const TransientSettings& s, std::uint64_t seed, const std::function<void(const TransientSample&)>& sink) {
  const double h = cell.config().step_s;
  const auto every = std::max<std::uint64_t>(1, static_cast<std::uint64_t>(std::llround(1.0 / (s.sample_hz * h))));
  const double stop = s.stop_s > 0 ? std::min(s.stop_s, program.duration_s()) : program.duration_s();
  const auto n_steps = static_cast<std::uint64_t>(std::llround(stop / h));
  const auto sources = chain_sources(sensors);
  const std::size_t nc = sensors.channels.size();
  std::vector<std::size_t> shift = alignment_shifts(sensors, s.sample_hz);
  if (!s.time_align) std::fill(shift.begin(), shift.end(), 0);
  const std::size_t look_ahead = shift.empty() ? 0 : *std::max_element(shift.begin(), shift.end());
  const std::uint64_t n_run = n_steps + look_ahead * every;
  // The last look_ahead + 1 samples as taken; the oldest is emitted with each reading taken from k_c later.
  std::deque<TransientSample> taken;
  std::uint64_t emitted = 0;
  const std::uint64_t n_out = n_steps / every + 1;
  auto take = [&](TransientSample x) {
    taken.push_back(std::move(x));
    if (taken.size() <= look_ahead) return;
    if (emitted < n_out) {
      TransientSample y = taken.front();
      for (std::size_t c = 0; c < shift.size(); ++c) {
        y.reading.measured[c] = taken[shift[c]].reading.measured[c];
        y.reading.clean[c] = taken[shift[c]].reading.clean[c];
      }
      y.t_s += s.time_offset_s;
      sink(y);
      ++emitted;
    }
    taken.pop_front();
  };
  double t = 0;
  try {
    CellRun run(cell, program.command(0.0), static_cast<double>(n_run) * h, sources, s.parameters);
    MeasurementChain chain(sensors, derive_seed(seed, kTransientStream));
    auto feed = [&](bool init) {
      const auto& v = run.values();
      std::vector<double> c(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(nc));
      if (init) chain.initialize(0.0, c, v[nc], v[nc + 1]);
      else chain.update(t, c, v[nc], v[nc + 1]);
    };
    feed(true);
    take({0.0, run.command(), chain.sample(), run.values()});
    for (std::uint64_t n = 1; n <= n_run; ++n) {
      run.command() = program.command(static_cast<double>(n - 1) * h);
      t = static_cast<double>(n - 1) * h;
      run.step();
      t = static_cast<double>(n) * h;
      feed(false);
      if (n % every == 0) take({t, run.command(), chain.sample(), run.values()});
    }
    run.finish();
  } catch (const std::exception& e) {
    throw std::runtime_error("transient: failed at t = " + text::fixed(t + s.time_offset_s, 2) + " s, during '" + program.event_at(t).what +
                             "': " + e.what());
  }
}

std::vector<ClosedLoopSegment> closed_loop_segments(const std::filesystem::path& tuning_dir, std::uint64_t seed,
                                                    double open_loop_s, double segment_s, double sample_hz) {
  // Seed streams of the segments (program and noise), independent of the open-loop program's.
  constexpr std::uint64_t kProgramStream = 0x636c70726f67ULL, kNoiseStream = 0x636c6e6f6973ULL;
  // Shorter holds than the open-loop program's: the cycles' fuel demand changes every second or two, and the
  // closed loop's boost-deficit states (p_im far below its target) follow each change.
  constexpr double kClosedLoopHoldMin_s = 1, kClosedLoopHoldMax_s = 6;
  std::vector<std::filesystem::path> files;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(tuning_dir, ec))
    if (e.is_regular_file() && e.path().extension() == ".ssv") files.push_back(e.path());
  if (ec || files.empty())
    throw std::runtime_error(tuning_dir.string() + ": no controller tunings (*.ssv) for the closed-loop segments");
  std::sort(files.begin(), files.end());
  std::vector<ClosedLoopSegment> v;
  double start = open_loop_s + 1.0 / sample_hz;
  for (std::size_t k = 0; k < files.size(); ++k) {
    ClosedLoopSegment sg;
    sg.tuning = files[k].stem().string();
    for (const auto& p : master::parse_ssv(files[k])) sg.parameters.emplace_back("mpc." + p.name, p.value);
    sg.options.duration_s = segment_s;
    sg.options.seed = derive_seed(seed, kProgramStream, k);
    sg.options.actuator_moves = false;
    sg.options.hold_min_s = kClosedLoopHoldMin_s;
    sg.options.hold_max_s = kClosedLoopHoldMax_s;
    sg.noise_seed = derive_seed(seed, kNoiseStream, k);
    sg.start_s = start;
    start += segment_s + 1.0 / sample_hz;
    v.push_back(std::move(sg));
  }
  return v;
}

}  // namespace dieselmpc::dyno

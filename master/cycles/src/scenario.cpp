#include "dieselmpc/cycles/scenario.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/text/number.hpp"
#include "dieselmpc/signals/signals.hpp"

namespace dieselmpc::cycles {

namespace {

using csv::CsvError;

// 0, h, 2h, ... (k*h, no accumulated rounding), then `end` itself.
std::vector<double> make_grid(double end, double h) {
  if (!(h > 0) || !std::isfinite(h)) throw std::invalid_argument("scenario: step must be positive and finite");
  if (!(end > 0)) throw std::invalid_argument("scenario: end time must be positive");
  std::vector<double> t;
  const auto k_end = static_cast<std::size_t>(std::floor(end / h + 1e-9));
  t.reserve(k_end + 2);
  // A step of 1/rate s (0.05, 0.01, ...): k / rate is the double nearest the decimal time, so the CSV
  // reads 0.15, not 0.15000000000000002 (k * 0.05).
  const double rate = std::round(1.0 / h);
  const bool decimal = std::abs(1.0 / h - rate) < 1e-9 * rate;
  for (std::size_t k = 0; k <= k_end; ++k) t.push_back(decimal ? double(k) / rate : double(k) * h);
  if (end - t.back() > 1e-9 * h) t.push_back(end);
  else t.back() = end;
  return t;
}

// Position of t among breakpoints bt (non-decreasing; a repeated time is a jump, the later row wins):
// the segment [j, j+1] and the weight of j+1. Before the first / after the last: hold.
struct Cursor {
  const std::vector<double>& bt;
  std::size_t j = 0;
  std::pair<std::size_t, double> at(double t) {
    const double eps = 1e-9;
    while (j + 1 < bt.size() && bt[j + 1] <= t + eps) ++j;
    if (j + 1 >= bt.size() || t <= bt[j]) return {j, 0.0};
    double w = (t - bt[j]) / (bt[j + 1] - bt[j]);
    return {j, std::clamp(w, 0.0, 1.0)};
  }
};

double lerp(const std::vector<double>& v, std::size_t j, double w) {
  return w == 0.0 ? v[j] : v[j] + w * (v[j + 1] - v[j]);
}

void check_options(const ScenarioOptions& o) {
  if (!(o.warmup_s >= 0) || !std::isfinite(o.warmup_s))
    throw std::invalid_argument("scenario: warm-up must be >= 0 s");
}

// A scenario on the communication grid that covers breakpoint times `time_s` after the warm-up: its signal
// vectors sized to the grid; `bt` receives the shifted breakpoints (the Cursor's).
Scenario empty_scenario(std::string name, const std::vector<double>& time_s, const ScenarioOptions& o,
                        std::vector<double>& bt) {
  Scenario s;
  s.name = std::move(name);
  s.warmup_s = o.warmup_s;
  s.step_s = o.step_s;
  bt.resize(time_s.size());
  for (std::size_t i = 0; i < bt.size(); ++i) bt[i] = o.warmup_s + time_s[i];
  s.t_s = make_grid(bt.back(), o.step_s);
  const std::size_t n = s.t_s.size();
  s.N_e_rpm.resize(n);
  s.w_inj_trg_mg.resize(n);
  s.M_ref_Nm.resize(n);
  s.motoring.resize(n);
  return s;
}

}  // namespace

Scenario cycle_scenario(const ReferenceCycle& c, const EngineCurves& engine, const FuelMap& map,
                        const ScenarioOptions& o) {
  validate(engine);
  validate(map);
  check_options(o);
  if (c.size() == 0) throw std::invalid_argument("cycle_scenario: empty cycle '" + c.name + "'");
  std::vector<double> bt;
  Scenario s = empty_scenario(c.name, c.time_s, o, bt);
  const std::size_t n = s.t_s.size();
  Cursor cur{bt};
  for (std::size_t k = 0; k < n; ++k) {
    auto [j, w] = cur.at(s.t_s[k]);
    const double N = lerp(c.N_e_rpm, j, w), M = lerp(c.M_ref_Nm, j, w);
    const bool both_motoring = c.motoring[j] && (w == 0.0 || c.motoring[j + 1]);
    const bool closed = both_motoring || M <= engine.M_motoring_Nm(N);
    s.N_e_rpm[k] = N;
    s.M_ref_Nm[k] = M;
    s.motoring[k] = closed ? 1 : 0;
    if (closed) {
      s.w_inj_trg_mg[k] = 0.0;
    } else {
      // Between two full-load records the interpolated demand can exceed the curve at the speed in
      // between: ask for full load, not more.
      const double fuel = map.fuel_for_torque_mg(N, std::min(M, engine.M_max_Nm(N)));
      if (!std::isfinite(fuel))
        throw std::runtime_error("cycle_scenario: " + c.name + ": fuel map gives no fuel for " + text::general(M) + " N.m at " +
                                 text::general(N) + " rpm (t = " + text::general(s.t_s[k]) + " s)");
      s.w_inj_trg_mg[k] = std::max(0.0, fuel);
    }
  }
  s.notes = c.describe();
  s.notes.push_back("record t of the schedule at " + text::general(o.warmup_s) + " + t s; the first record is held from 0 to " +
                    text::general(bt.front()) + " s (the warm-up and the schedule's t = 0 before its first record)");
  s.notes.push_back("1 Hz speed and torque interpolated linearly to a " + text::general(o.step_s) +
                    " s step, fuel from the torque->fuel map at each step");
  return s;
}

StepRampCase parse_step_ramp(const std::string& text, const std::string& source, double n_min, double n_max) {
  StepRampCase sr;
  sr.source = source;
  int col[3] = {-1, -1, -1};
  const char* names[3] = {"time_s", signals::N_e, signals::w_inj_trg};
  const char* units[3] = {"s", "rpm", "mg/stroke"};
  std::size_t ncols = 0, data_rows_seen = 0;
  bool header = false;
  std::istringstream in(text);
  std::string line;
  std::size_t no = 0;
  while (std::getline(in, line)) {
    ++no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#' || line.find_first_not_of(" \t") == std::string::npos) continue;
    auto f = csv::split_record(line);
    if (!header) {
      ncols = f.size();
      for (std::size_t c = 0; c < f.size(); ++c) {
        int k = -1;
        for (int q = 0; q < 3; ++q)
          if (f[c] == names[q]) k = q;
        if (k < 0) throw CsvError(source, no, c + 1, "unknown column '" + f[c] + "' (expected time_s,N_e,w_inj_trg)");
        if (col[k] >= 0) throw CsvError(source, no, c + 1, "column '" + f[c] + "' repeated");
        col[k] = static_cast<int>(c);
      }
      for (int k = 0; k < 3; ++k)
        if (col[k] < 0) throw CsvError(source, no, 0, std::string("missing column '") + names[k] + "'");
      header = true;
      continue;
    }
    if (f.size() != ncols)
      throw CsvError(source, no, 0, "expected " + std::to_string(ncols) + " fields, found " + std::to_string(f.size()));
    // A first row that is not numeric is the unit row: it must state the units the file is read in.
    if (data_rows_seen == 0 && sr.t_s.empty() && !csv::parse_number(f[static_cast<std::size_t>(col[0])])) {
      for (int k = 0; k < 3; ++k) {
        std::string u = f[static_cast<std::size_t>(col[k])];
        if (u.size() >= 2 && u.front() == '[' && u.back() == ']') u = u.substr(1, u.size() - 2);
        if (u != units[k])
          throw CsvError(source, no, static_cast<std::size_t>(col[k]) + 1,
                         std::string("unit of ") + names[k] + " must be '" + units[k] + "', found '" + u + "'");
      }
      ++data_rows_seen;
      continue;
    }
    ++data_rows_seen;
    double v[3];
    for (int k = 0; k < 3; ++k) {
      const auto c = static_cast<std::size_t>(col[k]);
      auto x = csv::parse_number(f[c]);
      if (!x || !std::isfinite(*x))
        throw CsvError(source, no, c + 1, std::string(names[k]) + ": '" + f[c] + "' is not a finite number");
      v[k] = *x;
    }
    const auto c0 = static_cast<std::size_t>(col[0]) + 1, c1 = static_cast<std::size_t>(col[1]) + 1,
               c2 = static_cast<std::size_t>(col[2]) + 1;
    if (sr.t_s.empty() && v[0] != 0.0)
      throw CsvError(source, no, c0, "the first row must be at time 0 (the end of the warm-up), found " + text::general(v[0]));
    if (!sr.t_s.empty()) {
      if (v[0] < sr.t_s.back())
        throw CsvError(source, no, c0, "time " + text::general(v[0]) + " s goes back (previous row " + text::general(sr.t_s.back()) + " s)");
      if (v[0] == sr.t_s.back() && sr.t_s.size() >= 2 && sr.t_s[sr.t_s.size() - 2] == v[0])
        throw CsvError(source, no, c0, "a third row at time " + text::general(v[0]) + " s (a step needs exactly two)");
    }
    if (v[1] < n_min || v[1] > n_max)
      throw CsvError(source, no, c1, "speed " + text::general(v[1]) + " rpm outside the plant's [" + text::general(n_min) + ", " + text::general(n_max) + "] rpm");
    if (v[2] < 0) throw CsvError(source, no, c2, "negative fuel " + text::general(v[2]) + " mg/stroke");
    sr.t_s.push_back(v[0]);
    sr.N_e_rpm.push_back(v[1]);
    sr.w_inj_mg.push_back(v[2]);
  }
  if (!header) throw CsvError(source, 0, 0, "no header row (time_s,N_e,w_inj_trg)");
  if (sr.t_s.size() < 2 || !(sr.t_s.back() > 0)) throw CsvError(source, 0, 0, "needs rows spanning a positive duration");
  return sr;
}

StepRampCase load_step_ramp(const std::filesystem::path& file, double n_min, double n_max) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw CsvError(file.string(), 0, 0, "cannot open step/ramp file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_step_ramp(ss.str(), file.string(), n_min, n_max);
}

Scenario step_ramp_scenario(const StepRampCase& sr, const FuelMap& map, ScenarioOptions o) {
  validate(map);
  check_options(o);
  std::vector<double> bt;
  Scenario s = empty_scenario("step_ramp", sr.t_s, o, bt);
  const std::size_t n = s.t_s.size();
  Cursor cur{bt};
  for (std::size_t k = 0; k < n; ++k) {
    auto [j, w] = cur.at(s.t_s[k]);
    s.N_e_rpm[k] = lerp(sr.N_e_rpm, j, w);
    s.w_inj_trg_mg[k] = lerp(sr.w_inj_mg, j, w);
    s.motoring[k] = s.w_inj_trg_mg[k] == 0.0 ? 1 : 0;
    s.M_ref_Nm[k] = map.torque_Nm(s.N_e_rpm[k], s.w_inj_trg_mg[k]);
  }
  s.notes.push_back("step/ramp case from " + sr.source + ": breakpoints linear in between, a repeated time is a step");
  s.notes.push_back("warm-up 0.." + text::general(o.warmup_s) + " s holds the first row; row t at " + text::general(o.warmup_s) +
                    " + t s; " + text::general(o.step_s) + " s step; reference torque from the fuel->torque map");
  return s;
}

std::vector<std::pair<std::string, master::TimeSeries>> Scenario::as_inputs() const {
  std::vector<std::pair<std::string, master::TimeSeries>> out;
  out.emplace_back(signals::N_e, master::TimeSeries(t_s, N_e_rpm, master::Interpolation::Linear, name + "." + signals::N_e));
  out.emplace_back(signals::w_inj_trg, master::TimeSeries(t_s, w_inj_trg_mg, master::Interpolation::Linear, name + "." + signals::w_inj_trg));
  out.emplace_back("M_e_ref", master::TimeSeries(t_s, M_ref_Nm, master::Interpolation::Linear, name + ".M_e_ref"));
  return out;
}

void write_scenario_csv(const std::filesystem::path& file, const Scenario& s, const std::vector<std::string>& comments) {
  std::vector<std::string> head;
  head.push_back("scenario " + s.name + ": exogenous inputs for dieselmpc simulate --input (docs/cycles.md)");
  head.push_back("warm-up: 0.." + text::general(s.warmup_s) + " s (KPIs start at " + text::general(s.warmup_s) + " s)");
  head.insert(head.end(), s.notes.begin(), s.notes.end());
  head.insert(head.end(), comments.begin(), comments.end());
  csv::Writer w(file, {"time", signals::N_e, signals::w_inj_trg, "M_e_ref"}, {"s", "rpm", "mg/stroke", "N.m"}, head);
  w.set_flush_interval(1.0);
  double row[4];
  for (std::size_t k = 0; k < s.size(); ++k) {
    row[0] = s.t_s[k];
    row[1] = s.N_e_rpm[k];
    row[2] = s.w_inj_trg_mg[k];
    row[3] = s.M_ref_Nm[k];
    w.write_row(row);
  }
  w.flush();
}

}  // namespace dieselmpc::cycles

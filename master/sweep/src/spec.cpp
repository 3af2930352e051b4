#include "dieselmpc/sweep/spec.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/sweep/hash.hpp"

namespace fs = std::filesystem;

namespace dieselmpc::sweep {

namespace {

std::string trim(std::string s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

std::vector<std::string> split_list(const std::string& v) {
  std::vector<std::string> out;
  std::string item;
  std::istringstream in(v);
  while (std::getline(in, item, ',')) {
    item = trim(item);
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

std::vector<std::string> words(const std::string& v) {
  std::vector<std::string> out;
  std::istringstream in(v);
  for (std::string w; in >> w;) out.push_back(w);
  return out;
}

class Parser {
public:
  Parser(const fs::path& file) : file_(file) {}
  std::string where(std::size_t line) const { return file_.string() + ":" + std::to_string(line); }
  [[noreturn]] void fail(std::size_t line, const std::string& what) const { throw SweepError(where(line) + ": " + what); }

  double number(std::size_t line, const std::string& key, const std::string& text) const {
    const auto v = csv::parse_number(text);
    if (!v || !std::isfinite(*v)) fail(line, key + ": '" + text + "' is not a finite number");
    return *v;
  }
  std::int64_t integer(std::size_t line, const std::string& key, const std::string& text) const {
    const double v = number(line, key, text);
    if (v != std::floor(v) || std::fabs(v) > 9.0e15) fail(line, key + ": '" + text + "' is not an integer");
    return static_cast<std::int64_t>(v);
  }

private:
  fs::path file_;
};

// SplitMix64: portable, so a seeded design is the same everywhere.
struct SplitMix64 {
  std::uint64_t s;
  std::uint64_t next() {
    std::uint64_t z = (s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }  // [0, 1)
  std::size_t below(std::size_t n) { return static_cast<std::size_t>(uniform() * static_cast<double>(n)); }
};

}  // namespace

std::string value_text(double v) { return csv::format_number(v); }

Spec load_spec(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw SweepError("sweep spec " + file.string() + ": cannot be read");
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_spec(ss.str(), fs::absolute(file));
}

Spec parse_spec(const std::string& text, const fs::path& file) {
  Parser p(file);
  Spec s;
  s.file = file;
  s.text = text;
  const fs::path base = file.parent_path();
  auto path_of = [&](const std::string& v) { return (base / v).lexically_normal(); };

  std::set<std::string> seen;
  std::size_t samples_line = 0, design_line = 0;
  bool version_seen = false, design_seed_given = false;
  std::istringstream in(text);
  std::string raw;
  std::size_t line = 0;
  while (std::getline(in, raw)) {
    ++line;
    const std::string l = trim(raw);
    if (l.empty() || l[0] == '#') continue;
    if (!version_seen) {
      const auto w = words(l);
      if (w.size() != 2 || w[0] != "dieselmpc-sweep")
        p.fail(line, "the first line must be 'dieselmpc-sweep " + std::to_string(kSpecVersion) + "' (format and version), not '" + l + "'");
      if (w[1] != std::to_string(kSpecVersion))
        p.fail(line, "spec format version " + w[1] + " is not supported (this dieselmpc reads version " +
                         std::to_string(kSpecVersion) + ")");
      version_seen = true;
      continue;
    }
    const auto eq = l.find('=');
    if (eq == std::string::npos) p.fail(line, "expected 'key = value', got '" + l + "'");
    std::string key = trim(l.substr(0, eq));
    const std::string value = trim(l.substr(eq + 1));
    if (value.empty()) p.fail(line, key + ": no value");

    if (key.rfind("param ", 0) == 0 || key.rfind("param\t", 0) == 0) {
      SweptParameter sp;
      sp.name = trim(key.substr(6));
      sp.origin = p.where(line);
      if (sp.name.find('.') == std::string::npos || sp.name.front() == '.' || sp.name.back() == '.')
        p.fail(line, "parameter '" + sp.name + "': write it as component.variable (e.g. mpc.alpha)");
      for (const auto& o : s.parameters)
        if (o.name == sp.name) p.fail(line, "parameter '" + sp.name + "' swept twice (first at " + o.origin + ")");
      const auto w = words(value);
      const std::string& kind = w[0];
      auto num = [&](std::size_t i) { return p.number(line, sp.name, w[i]); };
      if (kind == "list") {
        if (w.size() < 2) p.fail(line, sp.name + ": 'list' needs at least one value");
        for (std::size_t i = 1; i < w.size(); ++i) sp.levels.push_back(num(i));
      } else if (kind == "linspace" || kind == "logspace") {
        if (w.size() != 4) p.fail(line, sp.name + ": '" + kind + " LO HI N' expected");
        const double lo = num(1), hi = num(2);
        const std::int64_t n = p.integer(line, sp.name, w[3]);
        if (n < 1 || n > 100000) p.fail(line, sp.name + ": " + kind + " count " + w[3] + " outside 1..100000");
        if (kind == "logspace" && !(lo > 0 && hi > 0)) p.fail(line, sp.name + ": logspace needs positive bounds");
        for (std::int64_t i = 0; i < n; ++i) {
          const double f = n == 1 ? 0.0 : static_cast<double>(i) / static_cast<double>(n - 1);
          sp.levels.push_back(kind == "linspace" ? lo + f * (hi - lo) : std::exp(std::log(lo) + f * (std::log(hi) - std::log(lo))));
        }
        sp.levels.back() = n == 1 ? lo : hi;  // the end points exactly as written
        sp.levels.front() = lo;
      } else if (kind == "files") {
        if (w.size() < 2) p.fail(line, sp.name + ": 'files' needs at least one file");
        for (std::size_t i = 1; i < w.size(); ++i) {
          sp.levels.push_back(static_cast<double>(i - 1));
          sp.texts.push_back(path_of(w[i]).string());
        }
      } else if (kind == "range") {
        if (w.size() != 3 && !(w.size() == 4 && w[3] == "log")) p.fail(line, sp.name + ": 'range LO HI [log]' expected");
        sp.lo = num(1);
        sp.hi = num(2);
        sp.log_scale = w.size() == 4;
        if (!(sp.hi > sp.lo)) p.fail(line, sp.name + ": range needs LO < HI");
        if (sp.log_scale && !(sp.lo > 0)) p.fail(line, sp.name + ": a log range needs positive bounds");
      } else {
        p.fail(line, sp.name + ": unknown sampling '" + kind + "' (list, linspace, logspace, files, range)");
      }
      s.parameters.push_back(std::move(sp));
      continue;
    }

    if (!seen.insert(key).second) p.fail(line, "'" + key + "' given twice");
    if (key == "system") s.system = path_of(value);
    else if (key == "tuning") s.tuning = path_of(value);
    else if (key == "scenarios") {
      s.scenarios = split_list(value);
      for (const auto& sc : s.scenarios)
        if (sc != "step_ramp" && sc != "whtc" && sc != "ftp")
          p.fail(line, "unknown scenario '" + sc + "' (step_ramp, whtc, ftp)");
      if (std::set<std::string>(s.scenarios.begin(), s.scenarios.end()).size() != s.scenarios.size())
        p.fail(line, "a scenario is listed twice");
    } else if (key == "duration_s") {
      s.duration_s = p.number(line, key, value);
      if (!(*s.duration_s > 0)) p.fail(line, "duration_s must be positive");
    } else if (key == "design") {
      design_line = line;
      if (value == "grid") s.design = Design::Grid;
      else if (value == "list") s.design = Design::List;
      else if (value == "lhs") s.design = Design::LatinHypercube;
      else p.fail(line, "unknown design '" + value + "' (grid, list, lhs)");
    } else if (key == "samples") {
      samples_line = line;
      const std::int64_t n = p.integer(line, key, value);
      if (n < 1 || n > 1000000) p.fail(line, "samples must be 1..1000000");
      s.samples = static_cast<std::size_t>(n);
    } else if (key == "design_seed") {
      const std::int64_t n = p.integer(line, key, value);
      if (n < 0) p.fail(line, "design_seed must not be negative");
      s.design_seed = static_cast<std::uint64_t>(n);
      design_seed_given = true;
    } else if (key == "seeds") {
      for (const auto& v : split_list(value)) {
        const auto seed = p.integer(line, key, v);
        if (std::find(s.seeds.begin(), s.seeds.end(), seed) != s.seeds.end()) p.fail(line, "seed " + v + " given twice");
        s.seeds.push_back(seed);
      }
    } else if (key == "seed_parameter") {
      if (value.find('.') == std::string::npos) p.fail(line, "seed_parameter: write it as component.variable");
      s.seed_parameter = value;
    } else if (key == "references") {
      s.references = split_list(value);
      for (const auto& r : s.references)
        if (r != "baseline" && r != "empc_a" && r != "empc_b" && r != "empc_c" && r != "empc_d")
          p.fail(line, "unknown reference tuning '" + r + "' (baseline, empc_a, empc_b, empc_c, empc_d)");
      if (std::set<std::string>(s.references.begin(), s.references.end()).size() != s.references.size())
        p.fail(line, "a reference is listed twice");
    } else if (key == "reference_dir") s.reference_dir = path_of(value);
    else if (key == "outputs") {
      if (value != "all") s.outputs = split_list(value);
    } else if (key == "pareto") {
      const auto xy = split_list(value);
      if (xy.size() != 2 || xy[0] == xy[1]) p.fail(line, "pareto: two different KPI names expected (x, y; both minimised)");
      s.pareto_x = xy[0];
      s.pareto_y = xy[1];
    } else if (key == "constraint") {
      const auto le = value.find("<=");
      if (le == std::string::npos) p.fail(line, "constraint: 'KPI <= VALUE' expected");
      Constraint c{trim(value.substr(0, le)), p.number(line, key, trim(value.substr(le + 2))), p.where(line)};
      if (c.kpi.empty()) p.fail(line, "constraint: no KPI name");
      s.constraint = c;
    } else if (key == "keep_series") {
      if (value != "true" && value != "false") p.fail(line, "keep_series: true or false");
      s.keep_series = value == "true";
    } else {
      p.fail(line, "unknown key '" + key +
                       "' (system, tuning, scenarios, duration_s, design, samples, design_seed, param NAME, seeds, "
                       "seed_parameter, references, reference_dir, outputs, pareto, constraint, keep_series)");
    }
  }
  const std::size_t end = line;
  if (!version_seen) p.fail(end, "empty spec: the first line must be 'dieselmpc-sweep " + std::to_string(kSpecVersion) + "'");
  if (s.system.empty()) p.fail(end, "no 'system = FILE.ssd'");
  if (s.tuning.empty()) p.fail(end, "no 'tuning = FILE.ssv' (the fixed part of the controller's parameters)");
  if (s.scenarios.empty()) p.fail(end, "no 'scenarios = ...'");
  if (s.parameters.empty() && s.references.empty()) p.fail(end, "nothing to run: no 'param' line and no references");
  if (s.reference_dir.empty()) s.reference_dir = s.tuning.parent_path();
  if (!s.seeds.empty() && s.seed_parameter.empty()) p.fail(end, "'seeds' given without 'seed_parameter' (which parameter a seed sets)");
  if (s.seeds.empty() && !s.seed_parameter.empty()) p.fail(end, "'seed_parameter' given without 'seeds'");
  for (const auto& sp : s.parameters) {
    const bool ranged = sp.levels.empty();
    if (s.design == Design::LatinHypercube && !ranged)
      throw SweepError(sp.origin + ": " + sp.name + ": design lhs samples ranges ('range LO HI [log]'), not levels");
    if (s.design != Design::LatinHypercube && ranged)
      throw SweepError(sp.origin + ": " + sp.name + ": 'range' is for design lhs; grid and list take list/linspace/logspace");
    if (s.design == Design::List && sp.levels.size() != s.parameters.front().levels.size())
      throw SweepError(sp.origin + ": " + sp.name + ": design list pairs the i-th values of every parameter, so all need " +
                       std::to_string(s.parameters.front().levels.size()) + " values (as " + s.parameters.front().name +
                       "), not " + std::to_string(sp.levels.size()));
  }
  if (s.design == Design::LatinHypercube) {
    if (s.samples == 0) p.fail(design_line ? design_line : end, "design lhs needs 'samples = N'");
    if (!design_seed_given) p.fail(design_line ? design_line : end, "design lhs needs 'design_seed = S' (the design is seeded)");
  } else if (samples_line) {
    p.fail(samples_line, "'samples' is for design lhs only");
  }
  return s;
}

std::vector<std::vector<double>> design_points(const Spec& s) {
  std::vector<std::vector<double>> pts;
  const std::size_t d = s.parameters.size();
  if (d == 0) return pts;
  switch (s.design) {
    case Design::Grid: {
      std::size_t n = 1;
      for (const auto& p : s.parameters) {
        if (n > 10000000 / p.levels.size()) throw SweepError(p.origin + ": the grid has more than 10^7 points");
        n *= p.levels.size();
      }
      pts.assign(n, std::vector<double>(d));
      for (std::size_t k = 0; k < n; ++k) {
        std::size_t rest = k;  // the last parameter varies fastest
        for (std::size_t j = d; j-- > 0;) {
          pts[k][j] = s.parameters[j].levels[rest % s.parameters[j].levels.size()];
          rest /= s.parameters[j].levels.size();
        }
      }
      break;
    }
    case Design::List: {
      const std::size_t n = s.parameters.front().levels.size();
      pts.assign(n, std::vector<double>(d));
      for (std::size_t k = 0; k < n; ++k)
        for (std::size_t j = 0; j < d; ++j) pts[k][j] = s.parameters[j].levels[k];
      break;
    }
    case Design::LatinHypercube: {
      // Each parameter's range in `samples` equal strata (in log space for a log range); every stratum
      // holds one point, at a seeded position inside it; strata are paired across parameters by
      // independent seeded permutations.
      const std::size_t n = s.samples;
      SplitMix64 rng{s.design_seed};
      pts.assign(n, std::vector<double>(d));
      for (std::size_t j = 0; j < d; ++j) {
        const auto& p = s.parameters[j];
        std::vector<std::size_t> perm(n);
        for (std::size_t i = 0; i < n; ++i) perm[i] = i;
        for (std::size_t i = n; i-- > 1;) std::swap(perm[i], perm[rng.below(i + 1)]);
        for (std::size_t i = 0; i < n; ++i) {
          const double u = (static_cast<double>(perm[i]) + rng.uniform()) / static_cast<double>(n);
          pts[i][j] = p.log_scale ? std::exp(std::log(p.lo) + u * (std::log(p.hi) - std::log(p.lo))) : p.lo + u * (p.hi - p.lo);
        }
      }
      break;
    }
  }
  return pts;
}

std::vector<RunPoint> expand(const Spec& s) {
  std::vector<RunPoint> runs;
  std::vector<std::optional<std::int64_t>> seeds;
  for (auto v : s.seeds) seeds.emplace_back(v);
  if (seeds.empty()) seeds.emplace_back();
  auto make_id = [](const RunPoint& r) {
    // The id is the run's content (scenario, tuning, seed, parameter values): reordering the spec or
    // adding points keeps the ids of the runs that stay.
    std::string content = r.scenario + "\n" + r.tuning + "\n" + (r.seed ? std::to_string(*r.seed) : "-") + "\n";
    auto sorted = r.values;
    std::sort(sorted.begin(), sorted.end());
    for (const auto& [n, v] : sorted) content += n + "=" + v + "\n";
    std::string id = r.scenario + "-" + r.tuning;
    if (r.seed) id += "-s" + std::to_string(*r.seed);
    if (!r.values.empty()) id += "-" + hex64(fnv1a64(content)).substr(0, 12);
    return id;
  };
  const auto pts = design_points(s);
  for (std::size_t k = 0; k < pts.size(); ++k)
    for (const auto& sc : s.scenarios)
      for (const auto& seed : seeds) {
        RunPoint r;
        r.scenario = sc;
        r.seed = seed;
        r.tuning = "sweep";
        r.point = k;
        for (std::size_t j = 0; j < pts[k].size(); ++j) {
          const auto& sp = s.parameters[j];
          r.values.emplace_back(sp.name, sp.texts.empty() ? value_text(pts[k][j]) : sp.texts[static_cast<std::size_t>(pts[k][j])]);
        }
        r.id = make_id(r);
        runs.push_back(std::move(r));
      }
  for (const auto& ref : s.references)
    for (const auto& sc : s.scenarios)
      for (const auto& seed : seeds) {
        RunPoint r;
        r.scenario = sc;
        r.seed = seed;
        r.tuning = ref;
        r.id = make_id(r);
        runs.push_back(std::move(r));
      }
  std::set<std::string> ids;
  for (const auto& r : runs)
    if (!ids.insert(r.id).second)
      throw SweepError(s.file.string() + ": two runs with the same parameter values (run " + r.id +
                       "): a list or grid repeats a value");
  return runs;
}

}  // namespace dieselmpc::sweep

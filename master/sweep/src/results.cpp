#include "dieselmpc/sweep/results.hpp"

#include <fstream>
#include <sstream>
#include <unistd.h>

#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/sweep/hash.hpp"

namespace fs = std::filesystem;

namespace dieselmpc::sweep {

namespace {

// Values are one line each: tabs, newlines and backslashes escaped.
std::string escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '\\') o += "\\\\";
    else if (c == '\n') o += "\\n";
    else if (c == '\t') o += "\\t";
    else if (c == '\r') o += "\\r";
    else o += c;
  }
  return o;
}

std::string unescape(const std::string& s) {
  std::string o;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] != '\\' || i + 1 == s.size()) {
      o += s[i];
      continue;
    }
    const char c = s[++i];
    o += c == 'n' ? '\n' : c == 't' ? '\t' : c == 'r' ? '\r' : c;
  }
  return o;
}

std::vector<std::string> fields(const std::string& line) {
  std::vector<std::string> out;
  std::size_t i = 0;
  while (true) {
    const auto j = line.find('\t', i);
    out.push_back(line.substr(i, j == std::string::npos ? std::string::npos : j - i));
    if (j == std::string::npos) break;
    i = j + 1;
  }
  return out;
}

std::string read_all(const fs::path& f) {
  std::ifstream in(f, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void write_atomically(const fs::path& target, const std::string& text) {
  fs::create_directories(target.parent_path());
  const fs::path tmp = target.parent_path() / ("." + target.filename().string() + ".tmp." + std::to_string(::getpid()));
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out << text;
    out.flush();
    if (!out) throw SweepError("writing " + tmp.string() + " failed (disk full?)");
  }
  std::error_code ec;
  fs::rename(tmp, target, ec);
  if (ec) throw SweepError("renaming " + tmp.string() + " to " + target.string() + ": " + ec.message());
}

}  // namespace

fs::path manifest_file(const fs::path& dir) { return dir / "manifest.tsv"; }
fs::path result_file(const fs::path& dir, const std::string& id) { return dir / "results" / (id + ".result"); }
fs::path series_scratch_file(const fs::path& dir, const std::string& id) { return dir / "series" / (id + ".csv"); }

void write_or_check_manifest(const Sweep& sw, const fs::path& dir) {
  const fs::path mf = manifest_file(dir);
  if (fs::exists(mf)) {
    const ManifestHeader m = read_manifest(dir);
    if (m.spec_hash != sw.spec_hash)
      throw SweepError(dir.string() + " holds the sweep of another spec (" + m.spec.string() + ", spec hash " + m.spec_hash +
                       "; this one: " + sw.spec_hash + "): results of different sweeps are not mixed; use another --out");
    if (m.binary_hash != sw.binary_hash)
      throw SweepError(dir.string() + " holds results of another dieselmpc binary or other FMUs (binary hash " + m.binary_hash +
                       "; this one: " + sw.binary_hash + "): results of different binaries are not mixed; use another --out");
    return;
  }
  std::ostringstream o;
  o << "# " << kManifestFormat << "\n";
  o << "#spec\t" << escape(sw.spec.file.string()) << "\n";
  o << "#spec_text_hash\t" << hex64(fnv1a64(sw.spec.text)) << "\n";
  o << "#spec_hash\t" << sw.spec_hash << "\n";
  o << "#binary\t" << escape(fs::absolute(sw.options.binary).string()) << "\n";
  o << "#binary_hash\t" << sw.binary_hash << "\n";
  o << "#fmu_dir\t" << escape(sw.options.fmu_dir ? fs::absolute(*sw.options.fmu_dir).string() : std::string()) << "\n";
  o << "#calibration_dir\t" << escape(fs::absolute(sw.options.calibration_dir).string()) << "\n";
  o << "#runs\t" << sw.runs.size() << "\n";
  o << "id\tscenario\ttuning\tseed\tpoint";
  for (const auto& p : sw.spec.parameters) o << "\t" << p.name;
  o << "\n";
  for (const auto& r : sw.runs) {
    o << r.id << "\t" << r.scenario << "\t" << r.tuning << "\t" << (r.seed ? std::to_string(*r.seed) : "") << "\t" << r.point;
    for (std::size_t j = 0; j < sw.spec.parameters.size(); ++j) o << "\t" << (r.values.empty() ? "" : escape(r.values[j].second));
    o << "\n";
  }
  write_atomically(mf, o.str());
}

ManifestHeader read_manifest(const fs::path& dir) {
  const fs::path mf = manifest_file(dir);
  std::ifstream in(mf, std::ios::binary);
  if (!in) throw SweepError(mf.string() + ": no manifest (is " + dir.string() + " a sweep folder?)");
  ManifestHeader m;
  std::string line;
  std::size_t n = 0, runs = 0;
  bool header = false, format = false;
  while (std::getline(in, line)) {
    ++n;
    const std::string where = mf.string() + ":" + std::to_string(n);
    if (n == 1) {
      if (line != std::string("# ") + kManifestFormat) throw SweepError(where + ": not a sweep manifest ('" + line + "')");
      format = true;
      continue;
    }
    const auto f = fields(line);
    if (!line.empty() && line[0] == '#') {
      if (f.size() != 2) throw SweepError(where + ": header line 'key<TAB>value' expected");
      const std::string v = unescape(f[1]);
      if (f[0] == "#spec") m.spec = v;
      else if (f[0] == "#spec_text_hash") m.spec_text_hash = v;
      else if (f[0] == "#spec_hash") m.spec_hash = v;
      else if (f[0] == "#binary") m.binary = v;
      else if (f[0] == "#binary_hash") m.binary_hash = v;
      else if (f[0] == "#fmu_dir") m.fmu_dir = v;
      else if (f[0] == "#calibration_dir") m.calibration_dir = v;
      else if (f[0] == "#runs") {
        const auto n_runs = csv::parse_number(v);
        if (!n_runs || *n_runs < 0) throw SweepError(where + ": #runs '" + v + "' is not a count");
        runs = static_cast<std::size_t>(*n_runs);
      }
      continue;
    }
    if (!header) {
      if (f.empty() || f[0] != "id") throw SweepError(where + ": the run table's header (id, scenario, ...) expected");
      header = true;
      continue;
    }
    if (line.empty()) continue;
    m.ids.push_back(f[0]);
  }
  if (!format || m.spec_hash.empty() || m.binary_hash.empty())
    throw SweepError(mf.string() + ": incomplete manifest (no spec or binary hash)");
  if (m.ids.size() != runs)
    throw SweepError(mf.string() + ": " + std::to_string(m.ids.size()) + " runs listed, the header says " + std::to_string(runs));
  return m;
}

void write_result(const fs::path& dir, const RunResultFile& r) {
  std::ostringstream o;
  o << kResultFormat << "\n";
  o << "id\t" << r.id << "\n";
  o << "spec_hash\t" << r.spec_hash << "\n";
  o << "binary_hash\t" << r.binary_hash << "\n";
  o << "scenario\t" << r.scenario << "\n";
  o << "tuning\t" << r.tuning << "\n";
  o << "seed\t" << (r.seed ? std::to_string(*r.seed) : "") << "\n";
  o << "point\t" << r.point << "\n";
  for (const auto& [n, v] : r.parameters) o << "parameter\t" << escape(n) << "\t" << escape(v) << "\n";
  o << "status\t" << (r.ok ? "ok" : "failed") << "\n";
  if (!r.ok) o << "error\t" << escape(r.error) << "\n";
  for (const auto& k : r.kpis) o << "kpi\t" << k.name << "\t" << escape(k.unit) << "\t" << csv::format_number(k.value) << "\n";
  o << "wall_s\t" << csv::format_number(r.wall_s) << "\n";
  o << "cpu_s\t" << csv::format_number(r.cpu_s) << "\n";
  o << "host\t" << escape(r.host) << "\n";
  o << "engine\t" << escape(r.engine) << "\n";
  const std::string body = o.str();
  write_atomically(result_file(dir, r.id), body + "checksum\t" + hex64(fnv1a64(body)) + "\n");
}

std::optional<RunResultFile> read_result(const fs::path& file, std::string& why) {
  if (!fs::exists(file)) {
    why = "no result file";
    return std::nullopt;
  }
  const std::string text = read_all(file);
  const auto cs = text.rfind("checksum\t");
  if (cs == std::string::npos || text.back() != '\n') {
    why = file.string() + ": not whole (no checksum line at the end)";
    return std::nullopt;
  }
  const std::string body = text.substr(0, cs);
  const std::string sum = text.substr(cs + 9, text.size() - cs - 10);
  if (sum != hex64(fnv1a64(body))) {
    why = file.string() + ": checksum does not match the contents (a damaged or edited file)";
    return std::nullopt;
  }
  RunResultFile r;
  std::istringstream in(body);
  std::string line;
  std::getline(in, line);
  if (line != kResultFormat) {
    why = file.string() + ": not a sweep result of this format ('" + line + "')";
    return std::nullopt;
  }
  bool status = false;
  try {
    while (std::getline(in, line)) {
      const auto f = fields(line);
      const std::string& k = f[0];
      auto at = [&](std::size_t i) -> std::string {
        if (i >= f.size()) throw SweepError("line '" + line + "' has too few fields");
        return unescape(f[i]);
      };
      if (k == "id") r.id = at(1);
      else if (k == "spec_hash") r.spec_hash = at(1);
      else if (k == "binary_hash") r.binary_hash = at(1);
      else if (k == "scenario") r.scenario = at(1);
      else if (k == "tuning") r.tuning = at(1);
      else if (k == "seed") {
        if (!at(1).empty()) r.seed = std::stoll(at(1));
      } else if (k == "point") r.point = std::stoul(at(1));
      else if (k == "parameter") r.parameters.emplace_back(at(1), at(2));
      else if (k == "status") {
        status = true;
        r.ok = at(1) == "ok";
      } else if (k == "error") r.error = at(1);
      else if (k == "kpi") {
        const auto v = csv::parse_number(at(3));
        if (!v) throw SweepError("KPI " + at(1) + ": '" + at(3) + "' is not a number");
        r.kpis.push_back({at(1), at(2), *v});
      } else if (k == "wall_s") r.wall_s = csv::parse_number(at(1)).value_or(0);
      else if (k == "cpu_s") r.cpu_s = csv::parse_number(at(1)).value_or(0);
      else if (k == "host") r.host = at(1);
      else if (k == "engine") r.engine = at(1);
      else throw SweepError("unknown line '" + line + "'");
    }
  } catch (const std::exception& e) {
    why = file.string() + ": " + e.what();
    return std::nullopt;
  }
  if (!status || r.id.empty()) {
    why = file.string() + ": no id or status";
    return std::nullopt;
  }
  return r;
}

std::vector<RunStatus> scan(const fs::path& dir, const ManifestHeader& m, const std::vector<std::string>& outputs) {
  std::vector<RunStatus> out;
  for (const auto& id : m.ids) {
    RunStatus st;
    st.id = id;
    const fs::path f = result_file(dir, id);
    if (!fs::exists(f)) {
      st.state = RunState::Missing;
      st.why = "no result yet";
      out.push_back(std::move(st));
      continue;
    }
    std::string why;
    auto r = read_result(f, why);
    if (!r) {
      st.state = RunState::Invalid;
      st.why = why;
    } else if (r->id != id) {
      st.state = RunState::Invalid;
      st.why = f.string() + ": holds run " + r->id;
    } else if (r->spec_hash != m.spec_hash || r->binary_hash != m.binary_hash) {
      st.state = RunState::Invalid;
      st.why = f.string() + ": from another spec or binary (spec hash " + r->spec_hash + ", binary hash " + r->binary_hash + ")";
    } else if (!r->ok) {
      st.state = RunState::Failed;
      st.why = r->error;
      st.result = std::move(r);
    } else {
      std::string lacking;
      for (const auto& name : outputs) {
        bool has = false;
        for (const auto& k : r->kpis) has = has || k.name == name;
        if (!has) lacking += (lacking.empty() ? "" : ", ") + name;
      }
      if (!lacking.empty()) {
        st.state = RunState::Invalid;
        st.why = f.string() + ": lacks the KPIs " + lacking;
      } else {
        st.state = RunState::Done;
        st.result = std::move(r);
      }
    }
    out.push_back(std::move(st));
  }
  return out;
}

}  // namespace dieselmpc::sweep

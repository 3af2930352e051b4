#include "dieselmpc/cycles/cycle_table.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/datadir/datadir.hpp"
#include "dieselmpc/text/number.hpp"

namespace dieselmpc::cycles {

namespace {

using csv::CsvError;

constexpr std::string_view kColumns[] = {"time_s", "speed_norm_pct", "torque_norm_pct", "motoring"};

std::string trim_cr(std::string_view line) {
  while (!line.empty() && (line.back() == '\r' || line.back() == '\n')) line.remove_suffix(1);
  return std::string(line);
}

bool blank(std::string_view s) { return s.find_first_not_of(" \t") == std::string_view::npos; }

}  // namespace

std::size_t CycleTable::motoring_count() const {
  return static_cast<std::size_t>(std::count(motoring.begin(), motoring.end(), std::uint8_t{1}));
}

std::size_t CycleTable::idle_count() const {
  std::size_t n = 0;
  for (std::size_t i = 0; i < size(); ++i)
    if (!motoring[i] && speed_pct[i] == 0.0 && torque_pct[i] == 0.0) ++n;
  return n;
}

CycleTable parse_cycle(std::string_view text, const std::string& source, const CycleLimits& limits,
                       std::string name, CycleKind kind) {
  CycleTable t;
  t.source = source;
  t.kind = kind;
  t.name = name.empty() ? std::filesystem::path(source).stem().string() : std::move(name);

  int col_index[4] = {-1, -1, -1, -1};
  std::size_t ncols = 0;
  bool have_header = false;
  std::size_t line_no = 0, pos = 0;
  while (pos <= text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string line = trim_cr(text.substr(pos, end - pos));
    pos = end + 1;
    ++line_no;
    if (line.empty() || line[0] == '#' || blank(line)) {
      if (end == text.size()) break;
      continue;
    }
    auto fields = csv::split_record(line);
    if (!have_header) {
      ncols = fields.size();
      for (std::size_t c = 0; c < fields.size(); ++c) {
        auto it = std::find(std::begin(kColumns), std::end(kColumns), fields[c]);
        if (it == std::end(kColumns))
          throw CsvError(source, line_no, c + 1, "unknown column '" + fields[c] +
                         "' (a cycle file has time_s,speed_norm_pct,torque_norm_pct,motoring)");
        auto k = static_cast<std::size_t>(it - std::begin(kColumns));
        if (col_index[k] >= 0) throw CsvError(source, line_no, c + 1, "column '" + fields[c] + "' repeated");
        col_index[k] = static_cast<int>(c);
      }
      for (std::size_t k = 0; k < 4; ++k)
        if (col_index[k] < 0)
          throw CsvError(source, line_no, 0, "missing column '" + std::string(kColumns[k]) + "'");
      have_header = true;
      if (end == text.size()) break;
      continue;
    }
    if (fields.size() != ncols)
      throw CsvError(source, line_no, 0, "expected " + std::to_string(ncols) + " fields, found " +
                     std::to_string(fields.size()));
    auto field = [&](std::size_t k) -> const std::string& { return fields[static_cast<std::size_t>(col_index[k])]; };
    auto col = [&](std::size_t k) { return static_cast<std::size_t>(col_index[k]) + 1; };
    auto number = [&](std::size_t k) {
      auto v = csv::parse_number(field(k));
      if (!v || !std::isfinite(*v))
        throw CsvError(source, line_no, col(k), std::string(kColumns[k]) + ": '" + field(k) + "' is not a finite number");
      return *v;
    };

    double time = number(0);
    double speed = number(1);
    double flag = number(3);
    if (flag != 0.0 && flag != 1.0)
      throw CsvError(source, line_no, col(3), "motoring flag must be 0 or 1, found '" + field(3) + "'");
    bool mot = flag == 1.0;
    double torque = std::nan("");
    if (field(2).empty()) {
      if (!mot)
        throw CsvError(source, line_no, col(2), "empty torque on a record not flagged motoring (motoring=0)");
    } else {
      if (mot)
        throw CsvError(source, line_no, col(2), "motoring record (motoring=1) with a torque value '" + field(2) +
                       "' (the schedule writes no torque on motoring records)");
      torque = number(2);
      if (torque < limits.torque_min_pct || torque > limits.torque_max_pct)
        throw CsvError(source, line_no, col(2), "torque " + text::general(torque) + " % outside [" + text::general(limits.torque_min_pct) +
                       ", " + text::general(limits.torque_max_pct) + "] %");
    }
    if (speed < limits.speed_min_pct || speed > limits.speed_max_pct)
      throw CsvError(source, line_no, col(1), "speed " + text::general(speed) + " % outside [" + text::general(limits.speed_min_pct) +
                     ", " + text::general(limits.speed_max_pct) + "] %");
    if (!t.time_s.empty()) {
      double dt = time - t.time_s.back();
      if (std::abs(dt - 1.0) > 1e-9)
        throw CsvError(source, line_no, col(0), "time " + text::general(time) + " s follows " + text::general(t.time_s.back()) +
                       " s: records must be 1 s apart and increasing");
    } else if (time < 0.0) {
      throw CsvError(source, line_no, col(0), "negative first time " + text::general(time) + " s");
    }
    t.time_s.push_back(time);
    t.speed_pct.push_back(speed);
    t.torque_pct.push_back(torque);
    t.motoring.push_back(mot ? 1 : 0);
    if (end == text.size()) break;
  }
  if (!have_header) throw CsvError(source, 0, 0, "no header row (time_s,speed_norm_pct,torque_norm_pct,motoring)");
  if (t.time_s.empty()) throw CsvError(source, 0, 0, "no records");
  if (limits.expected_records && t.size() != *limits.expected_records)
    throw CsvError(source, 0, 0, "expected " + std::to_string(*limits.expected_records) + " records for " + t.name +
                   ", found " + std::to_string(t.size()));
  return t;
}

CycleTable load_cycle(const std::filesystem::path& file, const CycleLimits& limits, std::string name,
                      CycleKind kind) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw CsvError(file.string(), 0, 0, "cannot open cycle file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_cycle(ss.str(), file.string(), limits, std::move(name), kind);
}

CycleTable load_whtc(const std::filesystem::path& file) {
  CycleLimits l;
  l.expected_records = 1800;
  return load_cycle(file, l, "WHTC", CycleKind::Whtc);
}

CycleTable load_ftp(const std::filesystem::path& file) {
  CycleLimits l;
  l.expected_records = 1199;
  return load_cycle(file, l, "FTP", CycleKind::Ftp);
}

std::filesystem::path default_cycles_dir() { return datadir::cycles_dir(); }

}  // namespace dieselmpc::cycles

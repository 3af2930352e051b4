// Normalized engine-dynamometer test cycles (WHTC, US heavy-duty FTP) as published by the
// regulations: one record per second with normalized speed and torque and a motoring flag.
//
// File layout (cycles/whtc.csv, cycles/ftp_hd.csv, copies of ../shared/cycles/):
//   time_s,speed_norm_pct,torque_norm_pct,motoring
//   1,0.0,0.0,0
//   ...,12.3,,1            <- motoring record: torque field empty, flag 1
// '#' lines are comments. load_cycle() checks what ../shared/cycles/verify_cycles.py checks — 1 s
// step, strictly increasing time, -5 <= speed <= 115 %, 0 <= torque <= 100 %, flag in {0,1}, flag 1
// exactly where the torque field is empty — and throws csv::CsvError naming file:line:column.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace dieselmpc::cycles {

enum class CycleKind { Whtc, Ftp, Other };

struct CycleTable {
  std::string name;    // "WHTC", "FTP" or the file stem
  std::string source;  // file the table came from
  CycleKind kind = CycleKind::Other;
  std::vector<double> time_s;             // record times, 1 s apart
  std::vector<double> speed_pct;          // normalized speed
  std::vector<double> torque_pct;         // normalized torque; NaN on motoring records
  std::vector<std::uint8_t> motoring;     // 1 = closed-throttle motoring record

  std::size_t size() const { return time_s.size(); }
  std::size_t motoring_count() const;
  // Records with speed 0 % and torque 0 % (the README's "idle points").
  std::size_t idle_count() const;
};

struct CycleLimits {
  double speed_min_pct = -5.0, speed_max_pct = 115.0;   // as verify_cycles.py
  double torque_min_pct = 0.0, torque_max_pct = 100.0;
  std::optional<std::size_t> expected_records;            // e.g. 1800 for the WHTC
};

// Reads and validates a cycle file. `name` labels the table ("" = the file stem).
CycleTable load_cycle(const std::filesystem::path& file, const CycleLimits& limits = {},
                      std::string name = "", CycleKind kind = CycleKind::Other);
// Same on text in memory; `source` names it in errors.
CycleTable parse_cycle(std::string_view text, const std::string& source, const CycleLimits& limits = {},
                       std::string name = "", CycleKind kind = CycleKind::Other);

// The two regulatory cycles, with their record counts checked (WHTC 1800, FTP 1199).
CycleTable load_whtc(const std::filesystem::path& file);
CycleTable load_ftp(const std::filesystem::path& file);

// The project's copies: <dir>/whtc.csv and <dir>/ftp_hd.csv; `dir` defaults to the repository's
// cycles/ folder as found at run time (dieselmpc/datadir/datadir.hpp: datadir::cycles_dir()).
std::filesystem::path default_cycles_dir();

}  // namespace dieselmpc::cycles

// Normalized cycle -> reference speed and torque of one engine, per the cycle's regulation
// (docs/cycles.md): WHTC by UN GTR No. 4, FTP by 40 CFR 86.1333 / 1065.610.
//
// Speeds are clamped to the engine's (= the plant's) range [n_min, n_max]; the torque is then
// denormalized at the clamped speed, because that is the speed the plant runs at. Clamped records
// are counted and flagged.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "dieselmpc/cycles/characteristic_speeds.hpp"
#include "dieselmpc/cycles/cycle_table.hpp"
#include "dieselmpc/cycles/engine_curves.hpp"

namespace dieselmpc::cycles {

// Reference torque of WHTC motoring records (GTR 4 allows either). The FTP always uses the engine's
// closed-throttle torque (40 CFR 1065.610), whatever is chosen here.
enum class WhtcMotoring {
  MotoringCurve,         // the engine's closed-throttle torque at that speed (default)
  FortyPercentFullLoad,  // -40 % of the full-load torque at that speed
};

struct DenormalizeOptions {
  WhtcMotoring whtc_motoring = WhtcMotoring::MotoringCurve;
  double grid_rpm = 0.5;  // sampling of the full-load curve for the characteristic speeds
};

struct ReferenceCycle {
  std::string name;
  CycleKind kind = CycleKind::Other;
  std::vector<double> time_s;           // record times of the schedule (1 s apart)
  std::vector<double> N_e_rpm;          // reference speed, clamped to the range
  std::vector<double> N_e_formula_rpm;  // the regulation's speed before clamping
  std::vector<double> M_ref_Nm;         // reference torque; motoring records: the motoring torque
  std::vector<std::uint8_t> motoring;   // 1 = closed-throttle record (zero fuel)
  std::vector<std::uint8_t> clamped;    // 1 = speed clamped to the range
  std::size_t clamped_low = 0, clamped_high = 0;
  std::optional<WhtcSpeeds> whtc;  // the characteristic speeds used (one of the two is set)
  std::optional<FtpSpeeds> ftp;
  WhtcMotoring whtc_motoring = WhtcMotoring::MotoringCurve;
  double n_min_rpm = 0, n_max_rpm = 0;

  std::size_t size() const { return time_s.size(); }
  std::size_t clamped_count() const { return clamped_low + clamped_high; }
  // One line per fact (characteristic speeds, motoring rule, clamping): for reports and CSV headers.
  std::vector<std::string> describe() const;
};

// Throws std::invalid_argument for a table of kind Other (no regulation to apply).
ReferenceCycle denormalize(const CycleTable& cycle, const EngineCurves& engine, const DenormalizeOptions& options = {});

}  // namespace dieselmpc::cycles

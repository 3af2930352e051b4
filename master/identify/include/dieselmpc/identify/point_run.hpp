// One operating point of the identification: the plant + emissions system at the baseline actuator positions,
// settled, then excited by independent random binary sequences on EGR, VGT and fuel, recorded at the
// airpath sample time (every communication step) and at the EMPC sample time (every r-th step).
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "dieselmpc/identify/least_squares.hpp"
#include "dieselmpc/identify/plant_mapping.hpp"
#include "dieselmpc/system/system.hpp"

namespace dieselmpc::identify {

struct ExcitationConfig {
  double ts_airpath_s = 0.05;    // airpath MPC sample time = communication step
  double ts_emissions_s = 0.1;   // EMPC sample time, an integer multiple of ts_airpath_s
  double settle_s = 10.0;        // baseline held before recording
  double record_s = 60.0;        // length of the excited record
  double clock_s = 0.5;          // RBS clock (a multiple of ts_emissions_s, so fuel is constant over an EMPC sample)
  double amp_egr_pct = 3.0;      // ± around the baseline EGR position [% points]
  double amp_vgt_pct = 3.0;      // ± around the baseline VGT position [% points, % open]
  double amp_fuel_frac = 0.03;   // ± fraction of the point's fuel ...
  double amp_fuel_min_mg = 0.5;  // ... but at least this [mg/stroke]
  // After the record: six settled holds at the baseline ± the excitation amplitude, one input at a time (EGR,
  // VGT, fuel), which measure the airpath's steady-state gains by central differences (the airpath fit keeps
  // them, least_squares.hpp). 0 = no holds: plain one-step LS for the airpath too.
  double hold_s = 20.0;  // the turbo at 500-900 rpm needs ~15 s to settle to the check's tolerance
  // A hold that has not passed the settling check (over its last 1 s) after hold_s goes on, checked at every step,
  // until it passes or reaches hold_max_s (then the point fails). The slowest mode decides: at 600 rpm / 125 mg
  // with the VGT nearly closed the turbo's time constant is ~6 s (airpath radius 0.992 at 0.05 s), 20 s are 3 of them.
  double hold_max_s = 60.0;
  // Tip-in holds (issue 12 item 4): two more settled holds after the six, at the airpath's state on a tip-in, the
  // deficit the closed loop runs into when the turbo lags: the EGR valve closed (egr_min, the others at the baseline)
  // and the VGT open to its end stop (vgt_max, the lowest boost the VGT gives at this speed and fuel). The emissions'
  // steady-state gains then come from baseline -> these holds (secants over the deficit's whole range) for the EGR
  // and VGT directions and from the fuel pair as before; the airpath's gains stay the small-move ones.
  bool tipin_holds = false;
  // How far the tip-in holds move from the baseline [%-points]; they stop at the range's end (∞: the end stops).
  double tipin_egr_pct = std::numeric_limits<double>::infinity(), tipin_vgt_pct = std::numeric_limits<double>::infinity();
  // Admissible ranges (the levels are shifted inside, never clipped): the plant's input ranges.
  double egr_min = 0, egr_max = 100, vgt_min = 20, vgt_max = 100, fuel_min = 1, fuel_max = 250;
  // Settling check over the last second before recording: |Δp_im| ≤ tol_p·p_im and |Δchi| ≤ tol_chi.
  double settle_tol_p_rel = 2e-3, settle_tol_chi_pct = 0.05;
  std::uint64_t seed = 20240611;
};

struct OperatingPoint {
  int i = 0, j = 0;         // grid indices (speed, fuel)
  double N_e_rpm = 0, w_inj_mg = 0;
  double u_egr_pct = 0, u_vgt_pct = 0;  // baseline positions
};

// The fuel input of the records is what the plant injected (its output w_inj_used, plant_applied_roles(), when
// it has one; else the command): a plant clamping or smoke-limiting the excitation then gives a model of what
// it did, and a note says by how much. The EGR/VGT inputs stay the commands, which the airpath model maps to
// p_im and chi_egr through the plant's actuator dynamics (the controller sends commands); their effective
// positions (u_egr_eff, u_vgt_eff) are compared with the commands where both are settled (end of the settling
// and of each hold), and a note names a plant that holds its actuator elsewhere (a clamp, a limit).
struct PointRecord {
  EmissionsRecord emissions;
  AirpathRecord airpath;
  double wall_s = 0;
  std::vector<std::string> notes;  // what the plant applied differently from the commands
};
// An effective position this far from its settled command is reported [%-points].
inline constexpr double kAppliedPositionTol_pct = 0.1;

// Throws std::runtime_error naming the point ("point (i, j) N_e .. rpm, w_inj .. mg: ...") on any failure:
// FMU errors, a plant that does not settle, non-finite outputs.
PointRecord run_point(const master::System& sys, const SystemConfig& cfg, const OperatingPoint& op,
                      const ExcitationConfig& ex);

std::string describe(const OperatingPoint& op);

// The excitation of EGR, VGT and fuel at this point (n samples at the airpath sample time), as run_point
// applies it: exposed so the tests can check levels and independence.
struct ExcitationSignals {
  std::vector<double> u_egr, u_vgt, w_inj;
};
// The hold levels: for input c (0 EGR, 1 VGT, 2 fuel), levels[2c] and levels[2c+1] are the high and low
// level (the excitation's two levels, shifted into range as the excitation's are).
std::array<double, 6> hold_levels(const OperatingPoint& op, const ExcitationConfig& ex);
// The inputs (EGR, VGT, fuel) of hold `seg`: 0-5 the pairs of hold_levels, 6 EGR closed and 7 VGT open (tip-in
// holds, by tipin_egr_pct / tipin_vgt_pct from the baseline, at most to the range's end), the others at the baseline.
std::array<double, 3> hold_inputs(const OperatingPoint& op, const ExcitationConfig& ex, int seg);
ExcitationSignals excitation_for(const OperatingPoint& op, const ExcitationConfig& ex, std::size_t n);

void validate(const ExcitationConfig& ex);

}  // namespace dieselmpc::identify

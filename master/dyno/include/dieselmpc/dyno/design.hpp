// The two test programs of the virtual test cell (docs/dyno.md):
//  - the steady-state design: an idle site plus speed-load sites spread over the map from motoring to the
//    full-load curve (Halton sequence, bases 2 and 3), and at each site the baseline EGR/VGT plus the eight
//    moves of a 3 x 3 face-centred pattern around it;
//  - the transient program: a seeded random sequence of tip-ins, tip-outs, speed ramps and actuator moves
//    inside the envelope, as piecewise-linear command traces.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "dieselmpc/dyno/envelope.hpp"

namespace dieselmpc::dyno {

// What the dyno commands: dyno speed, ECU fuel demand, EGR and VGT positions.
struct Command {
  double N_e_rpm = 0, w_inj_mg = 0, u_egr_pct = 0, u_vgt_pct = 0;
};

// ---------------------------------------------------------------------------------------- steady state
struct SteadyDesignOptions {
  std::size_t points = 306;
  std::size_t moves_per_site = 9;   // baseline + 8 moves (fewer: the first n of the move order)
  // Move sizes (percentage points of position). Wide enough that the steady-state cloud spans the travel the
  // controllers use (the EMPC drives EGR to 98 %): the trainer's Mahalanobis filter keeps transient samples
  // only inside that cloud (with +-15 / +-12 it removed 27 % of the wide-move transient program).
  double egr_step_pct = 30;
  double vgt_step_pct = 25;
  // The load axis of the Halton sites (load fraction r, Envelope::fuel_at): the first motoring_share of the
  // sequence's range sits at motoring (r = -1), the next low_load_share spans the overrun band up to the
  // lowest fuelled load (r in [-1, 0): very low load), the rest the fuelled range up to full load (r in
  // [0, 1]), and the last full_load_share at full load (r = 1). The cycles spend much of their time at the
  // two ends (WHTC, FTP: motoring, idle, full-load accelerations), so the network must have seen them.
  double motoring_share = 0.05;
  double low_load_share = 0.12;
  double full_load_share = 0.08;
  bool idle_site = true;  // site 1 is idle: lowest speed, zero brake torque (Envelope::fuel_idle_mg)
  // The low-speed edge the cycles visit (their idle and the FTP's negative speeds below it): besides the idle
  // site, idle at the warm idle speed (Envelope::N_e_idle_rpm, when above the lowest speed), motoring and full
  // load at the lowest speed. The ECU's maps (main SOI, rail pressure) take their lowest values there.
  bool low_speed_sites = true;
};

struct SteadyPoint {
  std::size_t index = 0;   // 1-based point number, in the order the cell runs them
  std::size_t site = 0;    // 1-based speed-load site
  std::size_t move = 0;    // 0 = baseline; 1..8 in the order of move_name()
  double load_fraction = 0;  // r of Envelope::fuel_at (-1 motoring, 0 lowest fuelled load, 1 full load)
  double u_egr_base_pct = 0, u_vgt_base_pct = 0;
  Command cmd;
  // "point 17 (site 2, EGR+ : N_e 1200 rpm, w_inj 150 mg, u_egr 45 %, u_vgt 60 %)"
  std::string label() const;
};
const char* move_name(std::size_t move);  // "baseline", "EGR+", "EGR-", "VGT+", ..., "EGR-VGT-"

// Sites sorted by speed then load (the order a cell runs them: few large speed changes); the last site gets
// the remainder when points is not a multiple of moves_per_site. Throws std::invalid_argument on nonsense.
std::vector<SteadyPoint> steady_state_design(const Envelope& env, const SteadyDesignOptions& opt);

// ------------------------------------------------------------------------------------------- transient
struct TransientOptions {
  double duration_s = 1200;
  std::uint64_t seed = 1;
  double initial_hold_s = 5;
  // Actuator moves: near the baseline, offsets up to the steady-state moves (SteadyDesignOptions); a
  // `wide_move_share` of them go to a position drawn over the whole travel of the envelope (EGR 0-100 %,
  // VGT 20-100 %), because the EMPC tunings drive the valves that far in closed loop (EGR to 98 %) and the
  // network must have seen those states (docs/dyno.md, "Transient set").
  double egr_offset_max_pct = 15;
  double vgt_offset_max_pct = 12;
  double wide_move_share = 0.5;
  // A share of the moved actuators goes to an end stop of the travel (EGR 0 or 100 %, VGT 20 or 100 %) in a
  // step of 0.01-0.05 s: the closed loop's controllers saturate the valves in single steps, and the EGR
  // actuator's second-order response then overshoots past the stop (effective position below 0 or above
  // 100 %), which the position feedback records.
  double end_stop_share = 0.25;
  // Event mix (shares of tip-in, tip-out, speed ramp, idle; the rest are actuator moves). An idle event ramps
  // the speed down to a speed between the envelope's lowest and the warm idle (Envelope::N_e_idle_rpm) at zero
  // brake torque and moves the actuators there as an actuator move does: the cycles spend a third of their
  // time at idle, under every controller's positions.
  double tip_in_share = 0.22, tip_out_share = 0.18, speed_ramp_share = 0.16, idle_share = 0.10;
  // A share of the speed ramps goes to the envelope's top speed: the FTP runs at its 2000 rpm for 6 % of its
  // time, and uniform targets left the data below 1942 rpm.
  double top_speed_share = 0.25;
  // A share of the tip-ins and tip-outs also moves both actuators, shortly after the fuel (coupled_delay,
  // coupled_move below), to the side of the travel an airpath controller takes on that load step: on a tip-in EGR
  // towards closed and VGT towards closed (to build boost; the turbo then lags the fuel and the smoke limiter
  // acts), on a tip-out EGR towards open and VGT towards closed. Independent moves reach those corners of the
  // (EGR, VGT) travel only by chance, while the closed loop sits there on every load step (issue 12 item 2,
  // docs/dyno.md "Coupled load steps"). Each actuator goes with chance 1/2 to the end stop of that side, 1/4 to a
  // position in the 30 % of the travel next to it, 1/4 anywhere in the travel.
  double coupled_step_share = 0.5;
  // The actuators of a coupled step start moving delay s after the load step and take move s.
  double coupled_delay_min_s = 0, coupled_delay_max_s = 1.5;
  double coupled_move_min_s = 0.05, coupled_move_max_s = 1.5;
  // false: no actuator-move events (the other events in their shares), for a cell whose controller sets the
  // actuators (the closed-loop segment, docs/dyno.md); the commands' EGR/VGT are then not used.
  bool actuator_moves = true;
  // Each event is followed by a hold drawn in [hold_min_s, hold_max_s].
  double hold_min_s = 2, hold_max_s = 12;
  // The band of the start speed and the speed ramps' targets (the top-speed ramps go to its top); 0: the
  // envelope's lowest / highest speed. Idle events still go to idle. A closed-loop drive program can aim at the
  // speeds where the closed loop's loaded airpath transients are (docs/dyno.md, `--closed-loop-speeds`).
  double speed_min_rpm = 0, speed_max_rpm = 0;
};

struct TransientEvent {
  double t_s;          // start
  std::string what;    // "tip-in to 85 % load in 0.4 s", ...
};

// The commands as functions of time: knots of (speed, load fraction, EGR offset, VGT offset) joined by
// straight lines; fuel = envelope fuel at that speed and load (overrun below load 0), EGR/VGT = baseline at
// (speed, fuel) plus the offsets, clamped to the travel.
class TransientProgram {
public:
  TransientProgram(const Envelope& env, const TransientOptions& opt);
  Command command(double t_s) const;
  const std::vector<TransientEvent>& events() const { return events_; }
  // The event running at t (for error messages).
  const TransientEvent& event_at(double t_s) const;
  double duration_s() const { return opt_.duration_s; }
  const TransientOptions& options() const { return opt_; }

private:
  struct Knot {
    double t, N, r, d_egr, d_vgt;
  };
  void add(double t, double N, double r, double de, double dv);
  Envelope env_;
  TransientOptions opt_;
  std::vector<Knot> knots_;
  std::vector<TransientEvent> events_;
};

// Seed mixing for independent, reproducible streams (splitmix64 finaliser of seed ^ tagged stream id).
std::uint64_t derive_seed(std::uint64_t seed, std::uint64_t stream, std::uint64_t index = 0);

}  // namespace dieselmpc::dyno

// The calibration's plant as any FMI 2.0 Co-Simulation plant FMU, through the master's import layer
// (master/import: Fmu, Instance): a steady operating point is the FMU initialised at constant inputs and, unless
// it starts at the steady state of its inputs (probed once, stated), simulated until its outputs settle. The
// engine-out emissions are the EmissionsPhysics model on the FMU's outputs, as in the virtual test cell.
// Variables are found by the names and units of ../shared/DESIGN.md (docs/dieselairpath.md, "The FMU").
#pragma once

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "dieselmpc/calibrate/engine_point.hpp"

namespace dieselmpc::master {
class Fmu;
}

namespace dieselmpc::calibrate {

struct FmiPlantOptions {
  std::vector<std::pair<std::string, std::string>> parameters;  // NAME=VALUE set before each initialisation
  double step_s = 0.05;           // communication step while settling
  double settle_window_s = 1.0;   // the outputs are compared at the ends of consecutive windows this long
  double settle_tol_rel = 1e-6;   // largest relative change over a window that counts as settled
  double settle_max_s = 300.0;    // a point not settled after this long is a failed point
  // The engine-out emissions model's constants (its defaults: the fuel's q_HV, AFs, X_Oc and r_c); the
  // cylinder count is the plant's, from its fuel flow.
  emissionsphysics::Parameters emissions;
};

// An input's range: [min, max] and where it comes from ("declared in modelDescription.xml", or how it was probed).
struct InputRange {
  double min = 0, max = 0;
  std::string source;
};

class FmiPlant : public SteadyPlant {
public:
  // Checks the FMU's variables (a missing one, a wrong causality or a declared unit other than the
  // interface's is a CalibrationError naming the FMU and every such variable), reads or probes the input
  // ranges, finds the cylinder count from W_f and probes whether the FMU starts at steady state.
  FmiPlant(std::shared_ptr<const master::Fmu> fmu, FmiPlantOptions options = {});
  ~FmiPlant() override;
  FmiPlant(const FmiPlant&) = delete;
  FmiPlant& operator=(const FmiPlant&) = delete;

  PointResult evaluate(double N_e_rpm, double w_inj_mg, double u_egr_pct, double u_vgt_pct,
                       const std::optional<airpath::State>& warm_start) const override;
  // Linear extrapolation of the brake torque to zero fuel from the smallest fuel and twice it, at the same
  // speed and positions (an FMU does not publish the pumping and friction work).
  double motoring_torque_Nm(double N_e_rpm, double u_egr_pct, double u_vgt_pct,
                            const PointResult& at_min_fuel) const override;
  double w_inj_min_mg() const override { return fuel_.min; }
  double n_cyl() const override { return n_cyl_; }
  bool may_cut_fuel() const override { return true; }
  double q_HV_J_kg() const override { return options_.emissions.q_HV_J_kg; }

  const InputRange& speed_range() const { return speed_; }
  const InputRange& fuel_range() const { return fuel_; }
  const InputRange& egr_range() const { return egr_; }
  const InputRange& vgt_range() const { return vgt_; }
  bool starts_at_steady_state() const { return starts_steady_; }
  // "the FMU starts at the steady state of its inputs (probed ...)" or "simulated until ...".
  const std::string& steady_state_method() const { return method_; }
  std::string label() const;  // the FMU's file name and model name
  // Every declared or probed fact the tables' headers state (key, value).
  std::vector<std::pair<std::string, std::string>> header_entries() const;
  // Points evaluated so far, those continued from a neighbour because the FMU's own start failed there, and
  // the simulated seconds settling took (for the summary).
  struct Effort {
    long points = 0, continued = 0;
    double simulated_s = 0;
  };
  Effort effort() const;

  struct Impl;  // the FMU, its variables and a pool of instances (one per calibration thread at a time)

private:
  std::unique_ptr<Impl> impl_;
  FmiPlantOptions options_;
  InputRange speed_, fuel_, egr_, vgt_;
  double n_cyl_ = 0;
  bool starts_steady_ = false;
  std::string method_;
};

}  // namespace dieselmpc::calibrate

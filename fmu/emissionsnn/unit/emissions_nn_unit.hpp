#pragma once
// The EmissionsNN FMU: the paper's NOx/soot network (Sec. 2.1) as a quasi-static Co-Simulation unit.
// Inputs carry the DieselAirpath unit's names and interface units, so a system connects them by name.
// The paper's network is stateless: the outputs are a function of the current inputs only. A network with
// memory (weights `input_lag` lines, `train --input-lags`) also takes declared inputs through first-order lags,
// which the unit integrates over each step with the inputs held, started settled at initialization. The
// weights file (parameter `weights`) is loaded in fmi2EnterInitializationMode and checked against the declaration.
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "dieselmpc/fmu/unit.hpp"
#include "dieselmpc/emissionsnn/mlp_inference.hpp"

namespace dieselmpc::nn {

class EmissionsNnUnit final : public fmu::Unit {
 public:
  explicit EmissionsNnUnit(const fmu::UnitContext& ctx);

  fmu::ModelInfo model_info() const override;
  void declare(fmu::Declaration& d) override;
  void enter_initialization_mode(const fmu::Experiment& exp) override;
  void compute_initial_outputs() override;
  void update_feedthrough_outputs() override;
  fmu::StepResult do_step(double t_s, double h_s) override;
  // The state beyond the declared variables: the input lags' values (a network with memory) and which inputs
  // are outside the training range (for the once-per-excursion warning). A fresh instance restored from a
  // state loads the weights named by the restored `weights` parameter.
  void save_state(fmu::StateWriter& w) const override;
  void load_state(fmu::StateReader&) override;

  // The declared inputs and outputs, in declaration order (name, interface unit).
  struct Port {
    const char* name;
    const char* unit;
  };
  static const std::vector<Port>& input_ports();
  static const std::vector<Port>& output_ports();

 private:
  void load_weights();
  void evaluate(const char* where);
  void check_training_range();
  void settle_memory();  // every lag at its source input's value (a steady start)

  fmu::UnitContext ctx_;
  std::string weights_ = "emissions_nn.weights";
  std::string weights_path_;    // resolved, for messages
  std::string loaded_weights_;  // the parameter value net_ was loaded from
  double time_s_ = 0;

  // Inputs, in input_ports() order. Start values: an approximate mid-map operating point of the plant
  // (1500 rpm, 110 mg/stroke, EGR closed, VGT 75 %); only used until the importer sets the inputs.
  double in_[10] = {154.0, 6.0, 130.4, 1000.0, 1500.0, 155.8, 180.0, 268.6, 0.0, 75.0};
  double out_[2] = {0.0, 0.0};      // NOx [ppm], soot [%], within their physical ranges
  double net_out_[2] = {0.0, 0.0};  // the same before the range limits

  std::optional<MlpInference> net_;
  std::size_t in_map_[10] = {};   // declared input k -> network input in_map_[k]
  std::size_t out_map_[2] = {};   // declared output k -> network output out_map_[k]
  std::vector<double> x_, y_;     // network order, sized at load (predict allocates nothing)
  // The network's memory, one entry per lagged network input: its network index, the declared input it lags,
  // its time constant [s] and its value (empty for the paper's static network).
  struct Lag {
    std::size_t net_index = 0, source = 0;
    double tau_s = 0.0, value = 0.0;
  };
  std::vector<Lag> lags_;
  bool outside_[10] = {};         // declared input k is outside the training range (warned once per excursion)
};

}  // namespace dieselmpc::nn

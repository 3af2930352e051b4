#pragma once
// The test cell's exhaust analysers, between the cylinder-out values of the model and the "measured"
// columns a dynamometer exports: a transport delay (sample line), a first-order analyser lag and seeded
// Gaussian noise. The lag is integrated exactly for any sample time (no discretisation error for an input
// that is piecewise linear, or piecewise constant, between the samples fed), so a 10 Hz and a 1 kHz caller
// see the same analyser. The state is plain values and saves to / restores from bytes (no pointers), so an
// FMU can serialize it and a restored copy continues bit-identically.
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "dieselmpc/emissionsphysics/model.hpp"
#include "dieselmpc/emissionsphysics/noise.hpp"

namespace dieselmpc::emissionsphysics {

// How the signal is reconstructed between the samples fed to the analyser.
enum class InputHold : std::uint8_t {
  linear = 0,      // straight line between samples (first-order hold): smooth physical signals
  zero_order = 1,  // each sample holds until the next one (a co-simulation output held over a step)
};

struct AnalyserSpec {
  double transport_delay_s = 0;  // cylinder -> analyser
  double time_constant_s = 0;    // first-order lag; 0 = none
  double noise_abs = 0;          // standard deviation of the white noise per sample, in the reading's unit ...
  double noise_rel = 0;          // ... plus this fraction of the noise-free reading
  InputHold hold = InputHold::linear;
};

// Default levels (docs/emissionsphysics.md, "Test-cell sensors"): a heated-line chemiluminescence NOx
// analyser and a partial-flow opacimeter, inside the ranges of emissions-physics.md §B.6.
AnalyserSpec default_nox_analyser();    // 0.20 s delay, 0.35 s lag, 3 ppm + 1 % noise
AnalyserSpec default_opacimeter();      // 0.15 s delay, 0.10 s lag, 0.1 % opacity + 1 % noise

void validate(const AnalyserSpec& s, std::string_view name);

// Transport delay + first-order lag of one signal (deterministic).
class AnalyserDynamics {
 public:
  AnalyserDynamics(std::string name, AnalyserSpec spec);

  // Starts in steady state: the signal was `value` for all t <= t0_s and the analyser reads it.
  void initialize(double t0_s, double value);
  // Feeds the cylinder-out value at t_s (t_s >= the previous time; equal time changes nothing) and returns
  // the analyser's noise-free reading at t_s. Throws InvalidInputError for a non-finite value, UsageError
  // for time going backwards or a call before initialize().
  double update(double t_s, double value);

  double reading() const { return y_; }
  double time_s() const { return t_; }
  bool initialized() const { return initialized_; }
  const AnalyserSpec& spec() const { return spec_; }
  const std::string& name() const { return name_; }

  // Plain-value state, for copies and serialization.
  struct State {
    bool initialized = false;
    double t_s = 0, y = 0;
    std::vector<double> hist_t_s, hist_u;  // samples still needed by the delay (oldest first)
  };
  State state() const;
  void set_state(const State& s);  // throws UsageError if it is inconsistent

 private:
  double source_at(double r_s) const;
  void lag_over(double h_s, double u_a, double u_b);
  void prune();

  std::string name_;
  AnalyserSpec spec_;
  bool initialized_ = false;
  double t_ = 0, y_ = 0;
  std::vector<double> hist_t_, hist_u_;
};

struct TestCellSensorsConfig {
  AnalyserSpec nox = default_nox_analyser();
  AnalyserSpec smoke = default_opacimeter();  // noise in opacity % (the optical reading)
  std::uint64_t seed = 20240501;
  bool noise_enabled = true;
};

struct TestCellReading {
  double NOx_ppm;          // measured (lagged, delayed, noisy, >= 0)
  double opacity_pct;      // measured, in [0, opacity_max_pct]
  double soot_mg_m3;       // the opacimeter's mass concentration, from the measured opacity
  double NOx_ppm_clean;    // the same without noise
  double opacity_pct_clean;
  double soot_mg_m3_clean;
};

// NOx analyser + opacimeter. The opacimeter's lag acts on the gas in its chamber, i.e. on the soot
// concentration (linear in the extinction k); the optical reading N = 100 (1 - exp(-k L)) carries the
// noise, and the reported mass concentration is derived from it, as a real opacimeter does.
class TestCellSensors {
 public:
  static constexpr double opacity_max_pct = 99.9;

  TestCellSensors(const Parameters& model, TestCellSensorsConfig cfg);
  void initialize(double t0_s, double NOx_ppm, double soot_mg_m3);
  TestCellReading update(double t_s, double NOx_ppm, double soot_mg_m3);

  // Opaque, pointer-free serialization of everything future readings depend on.
  std::vector<std::uint8_t> save_state() const;
  void load_state(std::span<const std::uint8_t> bytes);  // UsageError naming what does not fit

 private:
  TestCellReading read(bool draw_noise);

  Parameters model_;
  TestCellSensorsConfig cfg_;
  AnalyserDynamics nox_, smoke_;
  GaussianNoise nox_noise_, opacity_noise_;
  TestCellReading last_{};
};

}  // namespace dieselmpc::emissionsphysics

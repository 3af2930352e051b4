// The test cell's measurement chain between the FMUs' outputs and the exported columns, as one sensor model:
// for every channel a transport delay, a first-order lag and seeded white noise (AnalyserDynamics,
// GaussianNoise), and the exhaust analysers (TestCellSensors: NOx analyser and opacimeter). Levels are those
// of docs/dyno.md; every channel's spec is written into the file headers.
// The lag is integrated exactly for any sample time (no discretisation error for an input that is piecewise
// linear, or piecewise constant, between the samples fed), so a 10 Hz and a 1 kHz caller see the same
// instrument. The analysers' state is plain values and saves to / restores from bytes (no pointers), so a
// restored copy continues bit-identically.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "dieselmpc/emissionsphysics/model.hpp"

namespace dieselmpc::dyno {

namespace ep = emissionsphysics;

// Seeded standard-normal source with a one-word state (splitmix64 + Box-Muller); portable: the same seed
// gives the same numbers on every platform and standard library (std::normal_distribution does not).
class GaussianNoise {
 public:
  explicit GaussianNoise(std::uint64_t seed) : s_(seed) {}
  double next();  // N(0, 1)
  std::uint64_t state() const { return s_; }
  void set_state(std::uint64_t s) { s_ = s; }

 private:
  double next_uniform_open();  // (0, 1)
  std::uint64_t s_;
};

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

  TestCellSensors(const ep::Parameters& model, TestCellSensorsConfig cfg);
  void initialize(double t0_s, double NOx_ppm, double soot_mg_m3);
  TestCellReading update(double t_s, double NOx_ppm, double soot_mg_m3);

  // Opaque, pointer-free serialization of everything future readings depend on.
  std::vector<std::uint8_t> save_state() const;
  void load_state(std::span<const std::uint8_t> bytes);  // UsageError naming what does not fit

 private:
  TestCellReading read(bool draw_noise);

  ep::Parameters model_;
  TestCellSensorsConfig cfg_;
  AnalyserDynamics nox_, smoke_;
  GaussianNoise nox_noise_, opacity_noise_;
  TestCellReading last_{};
};

// One exported channel measured from a co-simulation variable.
struct Channel {
  std::string column;       // exported name (the DESIGN.md variable name: what `train` expects)
  std::string unit;         // exported unit (the FMU's unit string)
  std::string source;       // "component.variable" in the test-cell system
  std::string instrument;   // for the header: "dyno torque flange", ...
  AnalyserSpec spec;    // delay, lag, noise
  double resolution = 0;    // quantisation step of the exported value (0: none)
  double range_min = -1e300, range_max = 1e300;  // instrument range: readings are clamped to it
};

// The 11 candidate inputs of the paper's Table 1 (same order) and the extra channels (fuel demand, EGR rate).
std::vector<Channel> default_channels();

// NOx and opacity analysers (emissionsphysics defaults) read the cylinder-out values of these variables.
struct EmissionSources {
  std::string nox = "cell.NOx";               // ppm
  std::string soot_mg_m3 = "cell.soot_mg_m3"; // mg/m3 (the opacimeter's physics acts on the concentration)
  std::string opacity = "cell.soot";          // % (cylinder-out opacity: only for the truth files)
};

struct SensorSettings {
  std::vector<Channel> channels = default_channels();
  EmissionSources emissions;
  TestCellSensorsConfig analysers;  // NOx analyser and opacimeter specs; seed set per run
  bool noise = true;
};

// One reading of every channel: measured values (channels, then NOx [ppm], opacity [%], soot [mg/m3]) and
// the same without noise (what the instruments' dynamics alone make of the signals).
struct Reading {
  std::vector<double> measured;
  std::vector<double> clean;
};

class MeasurementChain {
public:
  MeasurementChain(const SensorSettings& s, std::uint64_t seed);
  // Everything in steady state at t0: each instrument has read these values forever.
  void initialize(double t0_s, const std::vector<double>& channel_values, double nox_ppm, double soot_mg_m3);
  // Feeds the signals at t (non-decreasing); the instruments' dynamics advance.
  void update(double t_s, const std::vector<double>& channel_values, double nox_ppm, double soot_mg_m3);
  // A sample at the time of the last update: noise drawn for every channel (when enabled).
  Reading sample();
  std::size_t size() const { return s_.channels.size() + 3; }  // channels + NOx, opacity, soot mass

private:
  SensorSettings s_;
  std::vector<AnalyserDynamics> dyn_;
  std::vector<GaussianNoise> noise_;
  TestCellSensors exhaust_;
  TestCellReading last_{};
};

// Time alignment of the transient export, as a cell's post-processing does before emissions are related to
// the engine signals (40 CFR 1065.650(c)): each reading is shifted earlier by its instrument's mean delay
// (transport delay + lag), rounded down to the sample period (docs/dyno.md: why not the t50). One shift in
// samples per Reading::measured index (channels, NOx, opacity, soot mass); 0 for the fast instruments.
std::vector<std::size_t> alignment_shifts(const SensorSettings& s, double sample_hz);
// "alignment: NOx -0.4 s, soot -0.2 s, ..." for the file headers.
std::string describe_alignment(const SensorSettings& s, double sample_hz);

// "p_im: piezoresistive sensor, delay 0 s, lag 0.01 s, noise 0.2 kPa + 0.1 %" for each channel and analyser.
std::vector<std::string> describe_sensors(const SensorSettings& s);

}  // namespace dieselmpc::dyno

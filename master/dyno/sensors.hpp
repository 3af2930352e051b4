// The test cell's measurement chain between the FMUs' outputs and the exported columns: for every
// channel a transport delay, a first-order lag and seeded white noise (emissionsphysics::AnalyserDynamics
// and GaussianNoise), and the exhaust analysers (emissionsphysics::TestCellSensors: NOx analyser and
// opacimeter). Levels are those of docs/dyno.md; every channel's spec is written into the file headers.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "dieselmpc/emissionsphysics/sensor.hpp"

namespace dieselmpc::dyno {

namespace ep = emissionsphysics;

// One exported channel measured from a co-simulation variable.
struct Channel {
  std::string column;       // exported name (the DESIGN.md variable name: what `train` expects)
  std::string unit;         // exported unit (the FMU's unit string)
  std::string source;       // "component.variable" in the test-cell system
  std::string instrument;   // for the header: "dyno torque flange", ...
  ep::AnalyserSpec spec;    // delay, lag, noise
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
  ep::TestCellSensorsConfig analysers;  // NOx analyser and opacimeter specs; seed set per run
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
  std::vector<ep::AnalyserDynamics> dyn_;
  std::vector<ep::GaussianNoise> noise_;
  ep::TestCellSensors exhaust_;
  ep::TestCellReading last_{};
};

// Time alignment of the transient export, as a cell's post-processing does before emissions are related to
// the engine signals (40 CFR 1065.650(c)): each reading is shifted earlier by its instrument's t50, the time
// to half of a step response (transport delay + ln 2 x lag), rounded to the sample period. One shift in
// samples per Reading::measured index (channels, NOx, opacity, soot mass); 0 for the fast instruments.
std::vector<std::size_t> alignment_shifts(const SensorSettings& s, double sample_hz);
// "alignment: NOx -0.4 s, soot -0.2 s, ..." for the file headers.
std::string describe_alignment(const SensorSettings& s, double sample_hz);

// "p_im: piezoresistive sensor, delay 0 s, lag 0.01 s, noise 0.2 kPa + 0.1 %" for each channel and analyser.
std::vector<std::string> describe_sensors(const SensorSettings& s);

}  // namespace dieselmpc::dyno

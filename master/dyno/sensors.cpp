#include "dyno/sensors.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "dyno/design.hpp"

namespace dieselmpc::dyno {

namespace {
Channel ch(std::string column, std::string unit, std::string source, std::string instrument, double delay,
           double lag, double noise_abs, double noise_rel, double resolution = 0) {
  Channel c;
  c.column = std::move(column);
  c.unit = std::move(unit);
  c.source = std::move(source);
  c.instrument = std::move(instrument);
  c.spec.transport_delay_s = delay;
  c.spec.time_constant_s = lag;
  c.spec.noise_abs = noise_abs;
  c.spec.noise_rel = noise_rel;
  c.spec.hold = ep::InputHold::linear;
  c.resolution = resolution;
  return c;
}
}  // namespace

std::vector<Channel> default_channels() {
  // ECU quantities come over the calibration interface (XCP, 10 ms raster): one raster late, the set-points
  // as the ECU holds them (no noise), rail pressure from the rail sensor. Cell instruments: see docs/dyno.md.
  std::vector<Channel> v{
      ch("p_rail", "MPa", "plant.p_rail", "ECU rail-pressure sensor via XCP", 0.01, 0.02, 0.3, 0.002),
      ch("soi_main", "deg", "plant.soi_main", "ECU main injection timing via XCP (deg BTDC)", 0.01, 0, 0, 0, 0.01),
      ch("q_main", "mm3/stroke", "plant.q_main", "ECU main injection quantity via XCP", 0.01, 0, 0, 0, 0.01),
      ch("q_pilot", "mm3/stroke", "plant.q_pilot", "ECU pilot injection quantity via XCP", 0.01, 0, 0, 0, 0.01),
      ch("M_e", "N.m", "plant.M_e", "dyno in-line torque flange", 0, 0.02, 1.0, 0.002),
      ch("N_e", "rpm", "plant.N_e_used", "dyno speed encoder", 0, 0.01, 0.5, 0),
      ch("p_im", "kPa", "plant.p_im", "intake-manifold piezoresistive pressure sensor", 0, 0.01, 0.2, 0.001),
      ch("p_em", "kPa", "plant.p_em", "exhaust-manifold pressure sensor (cooled line)", 0.005, 0.02, 0.5, 0.002),
      ch("maf", "g/s", "plant.maf", "hot-film air-mass meter", 0, 0.03, 0.3, 0.005),
      ch("u_egr", "%", "plant.u_egr_eff", "EGR valve position feedback via XCP", 0.01, 0.005, 0.2, 0),
      ch("u_vgt", "%", "plant.u_vgt_eff", "VGT position feedback via XCP", 0.01, 0.005, 0.2, 0),
      ch("w_inj", "mg/stroke", "plant.w_inj_used", "ECU fuel demand via XCP", 0.01, 0, 0, 0, 0.01),
      ch("chi_egr", "%", "plant.chi_egr", "EGR rate from intake/exhaust CO2 (analyser bench)", 0.25, 0.4, 0.15, 0.01),
  };
  for (auto& c : v) {
    c.range_min = 0;  // no channel here reads below zero except the torque (motoring)
    if (c.unit == "%") c.range_max = 100;
  }
  for (auto& c : v)
    if (c.column == "M_e") c.range_min = -1e300;
  return v;
}

MeasurementChain::MeasurementChain(const SensorSettings& s, std::uint64_t seed)
    : s_(s), exhaust_(ep::Parameters{}, [&] {
        ep::TestCellSensorsConfig c = s.analysers;
        c.seed = derive_seed(seed, 0x6578686175737400ULL);
        c.noise_enabled = s.noise;
        return c;
      }()) {
  const auto& chan_ = s_.channels;
  dyn_.reserve(chan_.size());
  noise_.reserve(chan_.size());
  for (std::size_t i = 0; i < chan_.size(); ++i) {
    ep::validate(chan_[i].spec, chan_[i].column);
    dyn_.emplace_back(chan_[i].column, chan_[i].spec);
    noise_.emplace_back(derive_seed(seed, 0x6368616eULL, i));
  }
}

void MeasurementChain::initialize(double t0, const std::vector<double>& v, double nox, double soot) {
  for (std::size_t i = 0; i < dyn_.size(); ++i) dyn_[i].initialize(t0, v.at(i));
  exhaust_.initialize(t0, nox, soot);
  last_ = exhaust_.update(t0, nox, soot);
}

void MeasurementChain::update(double t, const std::vector<double>& v, double nox, double soot) {
  for (std::size_t i = 0; i < dyn_.size(); ++i) dyn_[i].update(t, v.at(i));
  last_ = exhaust_.update(t, nox, soot);
}

Reading MeasurementChain::sample() {
  Reading r;
  r.measured.resize(size());
  r.clean.resize(size());
  const auto& chan_ = s_.channels;
  for (std::size_t i = 0; i < dyn_.size(); ++i) {
    const double y = dyn_[i].reading();
    const auto& sp = chan_[i].spec;
    double m = y;
    if (s_.noise && (sp.noise_abs > 0 || sp.noise_rel > 0))
      m += (sp.noise_abs + sp.noise_rel * std::fabs(y)) * noise_[i].next();
    if (chan_[i].resolution > 0) m = std::round(m / chan_[i].resolution) * chan_[i].resolution;
    m = std::clamp(m, chan_[i].range_min, chan_[i].range_max);
    r.clean[i] = y;
    r.measured[i] = m;
  }
  const std::size_t k = dyn_.size();
  r.measured[k] = last_.NOx_ppm;
  r.measured[k + 1] = last_.opacity_pct;
  r.measured[k + 2] = last_.soot_mg_m3;
  r.clean[k] = last_.NOx_ppm_clean;
  r.clean[k + 1] = last_.opacity_pct_clean;
  r.clean[k + 2] = last_.soot_mg_m3_clean;
  return r;
}

namespace {
std::size_t shift_samples(const ep::AnalyserSpec& sp, double hz) {
  const double t50_s = sp.transport_delay_s + std::log(2.0) * sp.time_constant_s;
  return static_cast<std::size_t>(std::llround(t50_s * hz));
}
}  // namespace

std::vector<std::size_t> alignment_shifts(const SensorSettings& s, double hz) {
  std::vector<std::size_t> k;
  for (const auto& c : s.channels) k.push_back(shift_samples(c.spec, hz));
  k.push_back(shift_samples(s.analysers.nox, hz));
  k.push_back(shift_samples(s.analysers.smoke, hz));  // opacity
  k.push_back(shift_samples(s.analysers.smoke, hz));  // soot mass, from the opacity
  return k;
}

std::string describe_alignment(const SensorSettings& s, double hz) {
  const auto k = alignment_shifts(s, hz);
  std::string out = "alignment: readings shifted earlier by their instrument's t50 (delay + ln2 x lag), rounded to the "
                    "sample period:";
  const std::size_t nc = s.channels.size();
  char b[96];
  bool any = false;
  for (std::size_t i = 0; i < k.size(); ++i) {
    if (k[i] == 0 || i == nc + 2) continue;
    const std::string name = i < nc ? s.channels[i].column : (i == nc ? "NOx" : "soot and soot_mg_m3");
    std::snprintf(b, sizeof b, "%s %s %g s", any ? "," : "", name.c_str(), static_cast<double>(k[i]) / hz);
    out += b;
    any = true;
  }
  return out + (any ? "; the others by 0 (t50 below half a sample)" : " none (every t50 below half a sample)");
}

std::vector<std::string> describe_sensors(const SensorSettings& s) {
  std::vector<std::string> out;
  char b[512];
  auto line = [&](const std::string& name, const std::string& unit, const std::string& what,
                  const ep::AnalyserSpec& sp, double res) {
    char r[64] = "";
    if (res > 0) std::snprintf(r, sizeof r, ", resolution %g %s", res, unit.c_str());
    std::snprintf(b, sizeof b, "sensor %s [%s]: %s; delay %g s, lag %g s, noise sd %g %s + %g %% of reading%s",
                  name.c_str(), unit.c_str(), what.c_str(), sp.transport_delay_s, sp.time_constant_s, sp.noise_abs,
                  unit.c_str(), 100 * sp.noise_rel, r);
    out.emplace_back(b);
  };
  for (const auto& c : s.channels) line(c.column, c.unit, c.instrument + " (" + c.source + ")", c.spec, c.resolution);
  line("NOx", "ppm", "heated-line CLD analyser (" + s.emissions.nox + ")", s.analysers.nox, 0);
  line("soot", "%", "partial-flow opacimeter, opacity (" + s.emissions.soot_mg_m3 + ")", s.analysers.smoke, 0);
  if (!s.noise) out.emplace_back("sensor noise: disabled (--no-noise)");
  return out;
}

}  // namespace dieselmpc::dyno

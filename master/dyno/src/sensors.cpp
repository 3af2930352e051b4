#include "dieselmpc/dyno/sensors.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numbers>

#include "dieselmpc/emissionsphysics/errors.hpp"
#include "dieselmpc/dyno/design.hpp"

namespace dieselmpc::dyno {

double GaussianNoise::next_uniform_open() {
  // splitmix64 (Steele, Lea & Flood 2014), 53 random bits mapped into (0, 1).
  s_ += 0x9E3779B97F4A7C15ULL;
  std::uint64_t z = s_;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  z ^= z >> 31;
  return (static_cast<double>(z >> 11) + 0.5) * 0x1.0p-53;
}

double GaussianNoise::next() {
  // Box-Muller, one variate per pair (keeps the state a single word).
  const double u1 = next_uniform_open();
  const double u2 = next_uniform_open();
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

AnalyserSpec default_nox_analyser() {
  return AnalyserSpec{.transport_delay_s = 0.20, .time_constant_s = 0.35, .noise_abs = 3.0, .noise_rel = 0.01,
                      .hold = InputHold::linear};
}

AnalyserSpec default_opacimeter() {
  return AnalyserSpec{.transport_delay_s = 0.15, .time_constant_s = 0.10, .noise_abs = 0.1, .noise_rel = 0.01,
                      .hold = InputHold::linear};
}

void validate(const AnalyserSpec& s, std::string_view name) {
  const std::string c = "TestCell sensor '" + std::string(name) + "'";
  ep::detail::require_positive_parameter(c, "transport_delay_s", s.transport_delay_s, true);
  ep::detail::require_positive_parameter(c, "time_constant_s", s.time_constant_s, true);
  ep::detail::require_positive_parameter(c, "noise_abs", s.noise_abs, true);
  ep::detail::require_positive_parameter(c, "noise_rel", s.noise_rel, true);
  if (s.hold != InputHold::linear && s.hold != InputHold::zero_order)
    throw ep::InvalidParameterError(c + ": parameter 'hold' has no valid value");
}

// ---------------------------------------------------------------------------------------------------------
AnalyserDynamics::AnalyserDynamics(std::string name, AnalyserSpec spec) : name_(std::move(name)), spec_(spec) {
  validate(spec_, name_);
}

void AnalyserDynamics::initialize(double t0_s, double value) {
  ep::detail::require_finite("TestCell sensor '" + name_ + "'", "t", t0_s, "initialize");
  ep::detail::require_finite("TestCell sensor '" + name_ + "'", "value", value,
                             "initialize, t = " + ep::detail::format_number(t0_s) + " s");
  initialized_ = true;
  t_ = t0_s;
  y_ = value;
  hist_t_.assign(1, t0_s);
  hist_u_.assign(1, value);
}

double AnalyserDynamics::source_at(double r_s) const {
  // The cylinder-out signal at source time r_s (before the first sample: steady at the first value).
  const auto it = std::upper_bound(hist_t_.begin(), hist_t_.end(), r_s);
  if (it == hist_t_.begin()) return hist_u_.front();
  const std::size_t j = static_cast<std::size_t>(it - hist_t_.begin());  // hist_t_[j-1] <= r_s < hist_t_[j]
  if (j == hist_t_.size() || spec_.hold == InputHold::zero_order) return hist_u_[j - 1];
  const double w = (r_s - hist_t_[j - 1]) / (hist_t_[j] - hist_t_[j - 1]);
  return hist_u_[j - 1] + w * (hist_u_[j] - hist_u_[j - 1]);
}

void AnalyserDynamics::lag_over(double h_s, double u_a, double u_b) {
  // Exact solution of tau y' = u - y over h with u linear from u_a to u_b:
  //   y(h) = a y(0) + (1 - a) u_a + (u_b - u_a) (1 - tau (1 - a) / h),  a = exp(-h / tau).
  if (h_s <= 0) return;
  const double tau = spec_.time_constant_s;
  const double x = h_s / tau;
  const double one_minus_a = -std::expm1(-x);
  // 1 - (1 - a)/x loses all digits for small x; its series is x/2 - x^2/6 + x^3/24.
  const double ramp = x < 1e-4 ? x * (0.5 - x * (1.0 / 6.0 - x / 24.0)) : 1.0 - one_minus_a / x;
  y_ = (1.0 - one_minus_a) * y_ + one_minus_a * u_a + (u_b - u_a) * ramp;
}

void AnalyserDynamics::prune() {
  // Keep the last sample at or before the current source time and everything after it.
  const double r_now = t_ - spec_.transport_delay_s;
  const auto it = std::upper_bound(hist_t_.begin(), hist_t_.end(), r_now);
  if (it == hist_t_.begin()) return;
  const std::size_t keep_from = static_cast<std::size_t>(it - hist_t_.begin()) - 1;
  if (keep_from == 0) return;
  hist_t_.erase(hist_t_.begin(), hist_t_.begin() + static_cast<std::ptrdiff_t>(keep_from));
  hist_u_.erase(hist_u_.begin(), hist_u_.begin() + static_cast<std::ptrdiff_t>(keep_from));
}

double AnalyserDynamics::update(double t_s, double value) {
  const std::string component = "TestCell sensor '" + name_ + "'";
  if (!initialized_) throw ep::UsageError(component + ": update() before initialize()");
  ep::detail::require_finite(component, "t", t_s, "update");
  if (t_s < t_)
    throw ep::UsageError(component + ": time goes backwards (t = " + ep::detail::format_number(t_s) +
                         " s after t = " + ep::detail::format_number(t_) + " s)");
  ep::detail::require_finite(component, "value", value, "t = " + ep::detail::format_number(t_s) + " s");
  if (t_s == t_) return y_;

  hist_t_.push_back(t_s);
  hist_u_.push_back(value);
  const double r0 = t_ - spec_.transport_delay_s;
  const double r1 = t_s - spec_.transport_delay_s;
  if (spec_.time_constant_s > 0) {
    // Integrate piece by piece between the breakpoints of the delayed signal, so the result is exact.
    auto it = std::upper_bound(hist_t_.begin(), hist_t_.end(), r0);
    double ra = r0;
    while (ra < r1) {
      const double rb = (it != hist_t_.end() && *it < r1) ? *it : r1;
      const double ua = source_at(ra);
      const double ub = spec_.hold == InputHold::zero_order ? ua : source_at(rb);
      lag_over(rb - ra, ua, ub);
      ra = rb;
      if (it != hist_t_.end() && *it <= ra) ++it;
    }
  } else {
    y_ = source_at(r1);
  }
  t_ = t_s;
  prune();
  return y_;
}

AnalyserDynamics::State AnalyserDynamics::state() const { return State{initialized_, t_, y_, hist_t_, hist_u_}; }

void AnalyserDynamics::set_state(const State& s) {
  const std::string component = "TestCell sensor '" + name_ + "'";
  if (s.hist_t_s.size() != s.hist_u.size())
    throw ep::UsageError(component + ": saved state has " + std::to_string(s.hist_t_s.size()) + " sample times but " +
                         std::to_string(s.hist_u.size()) + " values");
  if (s.initialized && s.hist_t_s.empty()) throw ep::UsageError(component + ": saved state has an empty history");
  if (!std::isfinite(s.t_s) || !std::isfinite(s.y)) throw ep::UsageError(component + ": saved state is not finite");
  for (std::size_t i = 0; i < s.hist_t_s.size(); ++i) {
    if (!std::isfinite(s.hist_t_s[i]) || !std::isfinite(s.hist_u[i]) || (i > 0 && !(s.hist_t_s[i] > s.hist_t_s[i - 1])))
      throw ep::UsageError(component + ": saved history is not finite and increasing at sample " + std::to_string(i));
  }
  initialized_ = s.initialized;
  t_ = s.t_s;
  y_ = s.y;
  hist_t_ = s.hist_t_s;
  hist_u_ = s.hist_u;
}

// ---------------------------------------------------------------------------------------------------------
namespace {
constexpr char kMagic[8] = {'E', 'P', 'S', 'E', 'N', 'S', '0', '1'};

class Bytes {
 public:
  void put_u64(std::uint64_t v) {
    for (int i = 0; i < 8; ++i) buf.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
  }
  void put_f64(double v) { put_u64(std::bit_cast<std::uint64_t>(v)); }
  void put_vec(const std::vector<double>& v) {
    put_u64(v.size());
    for (double x : v) put_f64(x);
  }
  std::vector<std::uint8_t> buf;
};

class Reader {
 public:
  explicit Reader(std::span<const std::uint8_t> b) : b_(b) {}
  std::uint64_t u64(const char* what) {
    if (b_.size() - pos_ < 8) throw ep::UsageError(std::string("TestCellSensors: saved state ends inside ") + what);
    std::uint64_t v = 0;
    for (int i = 0; i < 8; ++i) v |= static_cast<std::uint64_t>(b_[pos_ + i]) << (8 * i);
    pos_ += 8;
    return v;
  }
  double f64(const char* what) { return std::bit_cast<double>(u64(what)); }
  std::vector<double> vec(const char* what) {
    const std::uint64_t n = u64(what);
    if (n > (b_.size() - pos_) / 8) throw ep::UsageError(std::string("TestCellSensors: saved state: length of ") + what + " exceeds the data");
    std::vector<double> v(n);
    for (auto& x : v) x = f64(what);
    return v;
  }
  std::size_t pos_ = 0;
  std::span<const std::uint8_t> b_;
};

void put_spec(Bytes& w, const AnalyserSpec& s) {
  w.put_f64(s.transport_delay_s);
  w.put_f64(s.time_constant_s);
  w.put_f64(s.noise_abs);
  w.put_f64(s.noise_rel);
  w.put_u64(static_cast<std::uint64_t>(s.hold));
}

void check_spec(Reader& r, const AnalyserSpec& s, const char* which) {
  const bool same = r.f64(which) == s.transport_delay_s && r.f64(which) == s.time_constant_s &&
                    r.f64(which) == s.noise_abs && r.f64(which) == s.noise_rel &&
                    r.u64(which) == static_cast<std::uint64_t>(s.hold);
  if (!same)
    throw ep::UsageError(std::string("TestCellSensors: saved state was made with another ") + which +
                         " configuration (delay, lag, noise or hold differ)");
}

void put_dyn(Bytes& w, const AnalyserDynamics::State& s) {
  w.put_u64(s.initialized ? 1 : 0);
  w.put_f64(s.t_s);
  w.put_f64(s.y);
  w.put_vec(s.hist_t_s);
  w.put_vec(s.hist_u);
}

AnalyserDynamics::State get_dyn(Reader& r, const char* which) {
  AnalyserDynamics::State s;
  const std::uint64_t init = r.u64(which);
  if (init > 1) throw ep::UsageError(std::string("TestCellSensors: saved state is corrupt in ") + which);
  s.initialized = init == 1;
  s.t_s = r.f64(which);
  s.y = r.f64(which);
  s.hist_t_s = r.vec(which);
  s.hist_u = r.vec(which);
  return s;
}
}  // namespace

TestCellSensors::TestCellSensors(const ep::Parameters& model, TestCellSensorsConfig cfg)
    : model_(model),
      cfg_(cfg),
      nox_("NOx", cfg.nox),
      smoke_("opacimeter", cfg.smoke),
      // Two independent streams from one seed.
      nox_noise_(cfg.seed ^ 0x4E4F78414E414C59ULL),
      opacity_noise_(cfg.seed ^ 0x534D4F4B454F5054ULL) {
  validate(model_);
}

void TestCellSensors::initialize(double t0_s, double NOx_ppm, double soot_mg_m3) {
  ep::detail::require_in_range("TestCellSensors", "NOx", NOx_ppm, 0, 1e7, "ppm", "initialize");
  ep::detail::require_in_range("TestCellSensors", "soot", soot_mg_m3, 0, 1e7, "mg/m^3", "initialize");
  nox_.initialize(t0_s, NOx_ppm);
  smoke_.initialize(t0_s, soot_mg_m3);
  last_ = read(true);
}

TestCellReading TestCellSensors::update(double t_s, double NOx_ppm, double soot_mg_m3) {
  if (nox_.initialized() && t_s == nox_.time_s()) return last_;
  const std::string where = "t = " + ep::detail::format_number(t_s) + " s";
  ep::detail::require_in_range("TestCellSensors", "NOx", NOx_ppm, 0, 1e7, "ppm", where);
  ep::detail::require_in_range("TestCellSensors", "soot", soot_mg_m3, 0, 1e7, "mg/m^3", where);
  nox_.update(t_s, NOx_ppm);
  smoke_.update(t_s, soot_mg_m3);
  last_ = read(true);
  return last_;
}

TestCellReading TestCellSensors::read(bool draw_noise) {
  TestCellReading r{};
  r.NOx_ppm_clean = std::max(0.0, nox_.reading());
  r.soot_mg_m3_clean = std::max(0.0, smoke_.reading());
  r.opacity_pct_clean = std::min(opacity_max_pct, opacity_pct_from_soot_mg_m3(model_, r.soot_mg_m3_clean));
  const bool noisy = draw_noise && cfg_.noise_enabled;
  const double z_nox = noisy ? nox_noise_.next() : 0.0;
  const double z_opa = noisy ? opacity_noise_.next() : 0.0;
  const double sd_nox = cfg_.nox.noise_abs + cfg_.nox.noise_rel * r.NOx_ppm_clean;
  const double sd_opa = cfg_.smoke.noise_abs + cfg_.smoke.noise_rel * r.opacity_pct_clean;
  // Analyser ranges: NOx cannot read below zero, the opacimeter reads within [0, 99.9] %.
  r.NOx_ppm = std::max(0.0, r.NOx_ppm_clean + sd_nox * z_nox);
  r.opacity_pct = std::clamp(r.opacity_pct_clean + sd_opa * z_opa, 0.0, opacity_max_pct);
  r.soot_mg_m3 = soot_mg_m3_from_opacity_pct(model_, r.opacity_pct);
  return r;
}

std::vector<std::uint8_t> TestCellSensors::save_state() const {
  Bytes w;
  for (char c : kMagic) w.buf.push_back(static_cast<std::uint8_t>(c));
  put_spec(w, cfg_.nox);
  put_spec(w, cfg_.smoke);
  w.put_u64(cfg_.noise_enabled ? 1 : 0);
  put_dyn(w, nox_.state());
  put_dyn(w, smoke_.state());
  w.put_u64(nox_noise_.state());
  w.put_u64(opacity_noise_.state());
  for (double v : {last_.NOx_ppm, last_.opacity_pct, last_.soot_mg_m3, last_.NOx_ppm_clean, last_.opacity_pct_clean,
                   last_.soot_mg_m3_clean})
    w.put_f64(v);
  return std::move(w.buf);
}

void TestCellSensors::load_state(std::span<const std::uint8_t> bytes) {
  if (bytes.size() < sizeof kMagic || std::memcmp(bytes.data(), kMagic, sizeof kMagic) != 0)
    throw ep::UsageError("TestCellSensors: saved state does not start with the EPSENS01 tag (not a sensor state, or another version)");
  Reader r(bytes);
  r.pos_ = sizeof kMagic;
  check_spec(r, cfg_.nox, "NOx analyser");
  check_spec(r, cfg_.smoke, "opacimeter");
  if (r.u64("noise flag") != (cfg_.noise_enabled ? 1u : 0u))
    throw ep::UsageError("TestCellSensors: saved state was made with noise switched the other way");
  const auto nox = get_dyn(r, "NOx analyser");
  const auto smoke = get_dyn(r, "opacimeter");
  const std::uint64_t s_nox = r.u64("NOx noise");
  const std::uint64_t s_opa = r.u64("opacity noise");
  TestCellReading last{};
  last.NOx_ppm = r.f64("last reading");
  last.opacity_pct = r.f64("last reading");
  last.soot_mg_m3 = r.f64("last reading");
  last.NOx_ppm_clean = r.f64("last reading");
  last.opacity_pct_clean = r.f64("last reading");
  last.soot_mg_m3_clean = r.f64("last reading");
  if (r.pos_ != bytes.size())
    throw ep::UsageError("TestCellSensors: saved state has " + std::to_string(bytes.size() - r.pos_) + " trailing bytes");
  // Validate everything before touching the live state, so a bad blob leaves the sensors unchanged.
  AnalyserDynamics nox_tmp(nox_.name(), cfg_.nox), smoke_tmp(smoke_.name(), cfg_.smoke);
  nox_tmp.set_state(nox);
  smoke_tmp.set_state(smoke);
  nox_ = std::move(nox_tmp);
  smoke_ = std::move(smoke_tmp);
  nox_noise_.set_state(s_nox);
  opacity_noise_.set_state(s_opa);
  last_ = last;
}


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
  c.spec.hold = InputHold::linear;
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
  for (auto& c : v) {
    if (c.column == "M_e") c.range_min = -1e300;
    // The position feedback reads the actuator's effective position, which the EGR actuator's second-order
    // response carries past the end stops on a fast move (the closed loop's u_egr_eff runs -7 ... 107 %):
    // the sensor's span is that of EmissionsNN's declared u_egr range, -20 ... 120 %.
    if (c.column == "u_egr" || c.column == "u_vgt") {
      c.range_min = -20;
      c.range_max = 120;
    }
  }
  return v;
}

MeasurementChain::MeasurementChain(const SensorSettings& s, std::uint64_t seed)
    : s_(s), exhaust_(ep::Parameters{}, [&] {
        TestCellSensorsConfig c = s.analysers;
        c.seed = derive_seed(seed, 0x6578686175737400ULL);
        c.noise_enabled = s.noise;
        return c;
      }()) {
  const auto& chan_ = s_.channels;
  dyn_.reserve(chan_.size());
  noise_.reserve(chan_.size());
  for (std::size_t i = 0; i < chan_.size(); ++i) {
    validate(chan_[i].spec, chan_[i].column);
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
// The whole samples not above the instrument's mean delay (delay + lag: the centroid of its impulse response,
// the shift that best lines a lagged reading up with a static model of the engine signal). The t50 (delay +
// ln2 x lag, rounded; 40 CFR 1065's step-response convention) was one sample short for the CLD: on session 6's
// transient set the noise-free engine NOx against the aligned reading misfit by 15.5 ppm (MAE) at its 0.4 s,
// 13.9 ppm at 0.5 s, 15.3 ppm at 0.6 s; the opacity by 0.164 % at 0.2 s (both rules) and 0.176 % at 0.3 s.
std::size_t shift_samples(const AnalyserSpec& sp, double hz) {
  const double mean_delay_s = sp.transport_delay_s + sp.time_constant_s;
  return static_cast<std::size_t>(std::floor(mean_delay_s * hz + 1e-9));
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
  std::string out = "alignment: readings shifted earlier by their instrument's mean delay (delay + lag), rounded down to the "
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
  return out + (any ? "; the others by 0 (mean delay below one sample)" : " none (every mean delay below one sample)");
}

std::vector<std::string> describe_sensors(const SensorSettings& s) {
  std::vector<std::string> out;
  char b[512];
  auto line = [&](const std::string& name, const std::string& unit, const std::string& what,
                  const AnalyserSpec& sp, double res) {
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

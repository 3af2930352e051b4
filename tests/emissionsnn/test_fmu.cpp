// The EmissionsNN FMU through its FMI 2.0 C API (dlopen, as an importer would): interface, lifecycle,
// outputs equal to the trainer's forward pass and to the inference library on the same weights file,
// bad weights files -> fmi2Error naming file and fault, resource name vs absolute-path override, FMU
// state, several instances in parallel threads.
#include <gtest/gtest.h>
#include "dieselmpc/test_paths.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "dieselmpc/md/model_description.hpp"
#include "dieselmpc/md/xml_io.hpp"
#include "dieselmpc/emissionsnn/mlp_inference.hpp"
#include "dieselmpc/nnweights/weights_file.hpp"
#include "dieselmpc/test_support/fmu_loader.hpp"
#include "dieselmpc/train/mlp_trainer.hpp"
#include "dieselmpc/train/train_pipeline.hpp"
#include "dieselmpc/train/rng.hpp"

#include <unistd.h>

namespace fs = std::filesystem;
namespace nn = dieselmpc::nn;
namespace tr = dieselmpc::train;

namespace {

// The contract of DESIGN.md: the plant's names and interface units.
const std::vector<std::pair<std::string, std::string>> kInputs = {
    {"p_rail", "MPa"}, {"soi_main", "deg"}, {"q_main", "mm3/stroke"}, {"M_e", "N.m"}, {"N_e", "rpm"},
    {"p_im", "kPa"},   {"p_em", "kPa"},     {"maf", "g/s"},           {"u_egr", "%"}, {"u_vgt", "%"}};

// One folder per test process: ctest runs the discovered tests as parallel processes.
fs::path temp_dir() {
  static const fs::path d = [] {
    fs::path p = fs::path(DMPC_TEST_BUILD_DIR "/tests/emissionsnn/tmp") / ("fmu_" + std::to_string(::getpid()));
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
  }();
  return d;
}

// A full-size network (10-1024-512-32-2) initialised as PyTorch would, with plausible z-score statistics.
// The file lists the inputs in a different order from the FMU's declaration, so the name mapping matters.
nn::NetworkWeights make_weights(std::uint64_t seed) {
  const std::vector<std::size_t> sizes = {10, 1024, 512, 32, 2};
  tr::Mlp net = tr::Mlp::zeros(sizes, nn::Activation::Relu, nn::Activation::Linear);
  tr::Rng rng(seed, tr::RngStream::Init);
  tr::init_like_pytorch(net, rng);
  nn::NetworkWeights w = nn::make_network(sizes, nn::Activation::Relu, nn::Activation::Linear);
  net.to_weights(w);
  const std::map<std::string, std::pair<double, double>> stats = {
      {"p_rail", {140, 30}}, {"soi_main", {5, 3}},   {"q_main", {110, 50}}, {"M_e", {900, 500}},
      {"N_e", {1300, 350}},  {"p_im", {170, 50}},    {"p_em", {200, 70}},   {"maf", {250, 90}},
      {"u_egr", {30, 20}},   {"u_vgt", {60, 15}}};
  for (std::size_t k : {4, 0, 1, 2, 3, 5, 6, 7, 9, 8}) {  // N_e first, u_vgt before u_egr
    const auto& [name, unit] = kInputs[k];
    w.inputs.push_back({name, unit, stats.at(name).first, stats.at(name).second});
  }
  w.outputs = {{"NOx", "ppm", 600, 250}, {"soot", "%", 8, 6}};
  w.provenance = {{"command", "tests/emissionsnn/test_fmu.cpp make_weights"}, {"seed", std::to_string(seed)}};
  return w;
}

fs::path write_test_weights(const std::string& name, const nn::NetworkWeights& w) {
  const fs::path p = temp_dir() / name;
  nn::write_weights(p, w);
  return p;
}

const fs::path& weights_a() {
  static const fs::path p = write_test_weights("a.weights", make_weights(11));
  return p;
}
const fs::path& weights_b() {
  static const fs::path p = write_test_weights("b.weights", make_weights(22));
  return p;
}

// A resources/ folder holding weights A under the FMU's default file name.
const fs::path& resource_dir_with_a() {
  static const fs::path d = [] {
    const fs::path r = temp_dir() / "resources_a";
    fs::create_directories(r);
    fs::copy_file(weights_a(), r / "emissions_nn.weights", fs::copy_options::overwrite_existing);
    return r;
  }();
  return d;
}

struct Fmu {
  Fmu() : lib(std::string(DMPC_TEST_FMU_DIR "/EmissionsNN") + "/binaries/linux64/EmissionsNN.so") {
    md = dieselmpc::md::parse_model_description_file(std::string(DMPC_TEST_FMU_DIR "/EmissionsNN") + "/modelDescription.xml");
  }
  dieselmpc::test_support::Fmi2Library lib;
  dieselmpc::md::ModelDescription md;
  const dieselmpc::md::ScalarVariable& var(const std::string& n) const {
    for (const auto& v : md.variables)
      if (v.name == n) return v;
    throw std::runtime_error("EmissionsNN has no variable " + n);
  }
};
Fmu& fmu() {
  static Fmu f;
  return f;
}

class Instance {
 public:
  explicit Instance(const fs::path& resources = resource_dir_with_a(), const std::string& name = "nn") {
    cb_ = std::make_unique<fmi2CallbackFunctions>(
        fmi2CallbackFunctions{dieselmpc::test_support::log_callback, nullptr, nullptr, nullptr, &log});
    const std::string uri = "file://" + resources.string();
    c_ = fmu().lib.fmi2Instantiate(name.c_str(), fmi2CoSimulation, fmu().md.guid.c_str(), uri.c_str(), cb_.get(),
                                   fmi2False, fmi2True);
    if (!c_) throw std::runtime_error("fmi2Instantiate failed: " + log.all());
  }
  ~Instance() { fmu().lib.fmi2FreeInstance(c_); }
  Instance(const Instance&) = delete;
  Instance& operator=(const Instance&) = delete;

  fmi2Status set_weights(const std::string& path) {
    const fmi2ValueReference vr = fmu().var("weights").value_reference;
    const char* s = path.c_str();
    return fmu().lib.fmi2SetString(c_, &vr, 1, &s);
  }
  fmi2Status enter() {
    const fmi2Status s = fmu().lib.fmi2SetupExperiment(c_, fmi2False, 0, 0, fmi2False, 0);
    if (s != fmi2OK) return s;
    return fmu().lib.fmi2EnterInitializationMode(c_);
  }
  fmi2Status initialize() {
    const fmi2Status s = enter();
    if (s != fmi2OK) return s;
    return fmu().lib.fmi2ExitInitializationMode(c_);
  }
  fmi2Status set(const std::string& n, double v) {
    const fmi2ValueReference vr = fmu().var(n).value_reference;
    return fmu().lib.fmi2SetReal(c_, &vr, 1, &v);
  }
  fmi2Status set_inputs(const std::array<double, 10>& x) {  // in kInputs order
    std::array<fmi2ValueReference, 10> vr;
    for (std::size_t k = 0; k < 10; ++k) vr[k] = fmu().var(kInputs[k].first).value_reference;
    return fmu().lib.fmi2SetReal(c_, vr.data(), 10, x.data());
  }
  // The network's outputs (before the physical range limits): what the library's predict returns.
  std::array<double, 2> outputs() { return read2("NOx_net", "soot_net"); }
  // The published outputs, limited to the physical ranges.
  std::array<double, 2> physical_outputs() { return read2("NOx", "soot"); }
  std::array<double, 2> read2(const char* a, const char* b) {
    const std::array<fmi2ValueReference, 2> vr = {fmu().var(a).value_reference, fmu().var(b).value_reference};
    std::array<double, 2> y = {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN()};
    EXPECT_EQ(fmu().lib.fmi2GetReal(c_, vr.data(), 2, y.data()), fmi2OK) << log.all();
    return y;
  }
  fmi2Status step(double t, double h) { return fmu().lib.fmi2DoStep(c_, t, h, fmi2True); }
  fmi2Component c() const { return c_; }
  dieselmpc::test_support::LogSink log;

 private:
  std::unique_ptr<fmi2CallbackFunctions> cb_;
  fmi2Component c_ = nullptr;
};

// Random operating points inside the training statistics' range, in kInputs order.
std::vector<std::array<double, 10>> operating_points(std::size_t n, std::uint64_t seed) {
  tr::Rng rng(seed, tr::RngStream::Synthetic);
  const std::array<std::pair<double, double>, 10> lohi = {{{60, 250}, {-3, 15}, {5, 250}, {-50, 2400}, {600, 2000},
                                                           {100, 330}, {110, 400}, {40, 600}, {0, 80}, {20, 100}}};
  std::vector<std::array<double, 10>> pts(n);
  for (auto& p : pts)
    for (std::size_t k = 0; k < 10; ++k) p[k] = lohi[k].first + (lohi[k].second - lohi[k].first) * rng.uniform01();
  return pts;
}

// The trainer's forward pass (Eigen, float32) on the file's parameters and statistics, in physical units.
std::array<double, 2> trainer_forward(const nn::NetworkWeights& w, const std::array<double, 10>& x) {
  const tr::Mlp net = tr::Mlp::from_weights(w);
  Eigen::MatrixXf X(10, 1);
  for (std::size_t i = 0; i < 10; ++i) {
    std::size_t k = 0;
    while (kInputs[k].first != w.inputs[i].name) ++k;
    X(static_cast<Eigen::Index>(i), 0) = static_cast<float>((x[k] - w.inputs[i].mean) / w.inputs[i].std);
  }
  tr::Workspace ws;
  const Eigen::MatrixXf& Y = tr::forward(net, X, ws);
  return {Y(0, 0) * w.outputs[0].std + w.outputs[0].mean, Y(1, 0) * w.outputs[1].std + w.outputs[1].mean};
}

// The inference library (the FMU's own code path) on the same file, inputs in the file's order.
// The library's outputs at operating point x; a network with memory's lags settled there (each at its source).
std::array<double, 2> library_predict(nn::MlpInference& inf, const std::array<double, 10>& x) {
  std::vector<double> xi(inf.input_count()), y(2);
  for (std::size_t k = 0; k < 10; ++k) xi[*inf.input_index(kInputs[k].first)] = x[k];
  for (std::size_t j = 0; j < xi.size(); ++j)
    if (inf.inputs()[j].is_lag()) xi[j] = xi[*inf.input_index(inf.inputs()[j].lag_source)];
  inf.predict(xi, y);
  return {y[*inf.output_index("NOx")], y[*inf.output_index("soot")]};
}

std::string read_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}
void write_file(const fs::path& p, const std::string& s) {
  std::ofstream(p, std::ios::binary) << s;
}

}  // namespace

TEST(EmissionsNnFmu, DeclaresThePlantNamedInterface) {
  std::size_t n_in = 0, n_out = 0;
  for (const auto& v : fmu().md.variables) {
    n_in += v.causality == "input";
    n_out += v.causality == "output";
  }
  EXPECT_EQ(n_in, 10u);
  EXPECT_EQ(n_out, 4u);  // NOx, soot and the network's values before the range limits
  for (const auto& [name, unit] : kInputs) {
    EXPECT_EQ(fmu().var(name).causality, "input") << name;
    EXPECT_EQ(fmu().var(name).unit, unit) << name;
  }
  EXPECT_EQ(fmu().var("NOx").unit, "ppm");
  EXPECT_EQ(fmu().var("soot").unit, "%");
  EXPECT_EQ(fmu().var("NOx_net").unit, "ppm");
  EXPECT_EQ(fmu().var("soot_net").unit, "%");
  EXPECT_EQ(fmu().var("weights").causality, "parameter");
  const auto findings = dieselmpc::md::check_semantics(fmu().md);
  EXPECT_FALSE(dieselmpc::md::has_errors(findings)) << dieselmpc::md::format_findings(findings);
  // Connectable by name: each input is an output (or, for the actuators, an input) of the plant with the same unit.
  const auto plant = dieselmpc::md::parse_model_description_file(std::string(DMPC_TEST_FMU_DIR "/DieselAirpath") + "/modelDescription.xml");
  for (const auto& [name, unit] : kInputs) {
    const dieselmpc::md::ScalarVariable* pv = nullptr;
    for (const auto& v : plant.variables)
      if (v.name == name) pv = &v;
    ASSERT_NE(pv, nullptr) << name << " is not a DieselAirpath variable";
    EXPECT_EQ(pv->unit, unit) << name;
    EXPECT_TRUE(pv->causality == "output" || name == "u_egr" || name == "u_vgt" || name == "N_e") << name;
  }
}

TEST(EmissionsNnFmu, LifecycleWithFeedthroughStepsTerminateAndReset) {
  Instance f;
  ASSERT_EQ(f.initialize(), fmi2OK) << f.log.all();
  EXPECT_TRUE(f.log.contains("loaded ")) << f.log.all();
  nn::MlpInference inf = nn::MlpInference::from_file(weights_a());
  const auto pts = operating_points(5, 3);
  double t = 0;
  for (const auto& p : pts) {
    ASSERT_EQ(f.set_inputs(p), fmi2OK) << f.log.all();
    const auto expect = library_predict(inf, p);
    EXPECT_EQ(f.outputs(), expect);  // direct feedthrough: readable before the step
    ASSERT_EQ(f.step(t, 0.1), fmi2OK) << f.log.all();
    t += 0.1;
    EXPECT_EQ(f.outputs(), expect);
  }
  EXPECT_EQ(fmu().lib.fmi2Terminate(f.c()), fmi2OK);
  EXPECT_EQ(f.step(t, 0.1), fmi2Error);  // not allowed after terminate
  ASSERT_EQ(fmu().lib.fmi2Reset(f.c()), fmi2OK) << f.log.all();
  ASSERT_EQ(f.initialize(), fmi2OK) << f.log.all();
  ASSERT_EQ(f.set_inputs(pts[0]), fmi2OK);
  ASSERT_EQ(f.step(0, 0.1), fmi2OK) << f.log.all();
  EXPECT_EQ(f.outputs(), library_predict(inf, pts[0]));
}

TEST(EmissionsNnFmu, OutputEqualsTheTrainersForwardPassAndTheLibrary) {
  const nn::NetworkWeights w = nn::read_weights(weights_a());
  nn::MlpInference inf = nn::MlpInference::from_file(weights_a());
  nn::MlpInference generic = nn::MlpInference::from_file(weights_a(), nn::KernelIsa::Generic);
  Instance f;
  ASSERT_EQ(f.initialize(), fmi2OK) << f.log.all();
  double t = 0, max_rel = 0;
  for (const auto& p : operating_points(40, 5)) {
    ASSERT_EQ(f.set_inputs(p), fmi2OK);
    ASSERT_EQ(f.step(t, 0.01), fmi2OK) << f.log.all();
    t += 0.01;
    const auto y = f.outputs();
    // Same code and kernel as the library: bit for bit.
    EXPECT_EQ(y, library_predict(inf, p));
    // The trainer (Eigen, run-time dispatched GEMM) sums in another order: float32 rounding only, measured in
    // units of the output's training std (the network's own scale).
    const auto ref = trainer_forward(w, p);
    const auto gen = library_predict(generic, p);
    for (std::size_t o = 0; o < 2; ++o) {
      const double rel = std::abs(y[o] - ref[o]) / w.outputs[o].std;
      max_rel = std::max(max_rel, rel);
      EXPECT_LT(rel, 2e-6) << "output " << o << ": FMU " << y[o] << ", trainer " << ref[o];
      EXPECT_LT(std::abs(y[o] - gen[o]) / w.outputs[o].std, 2e-6) << "generic kernel";
    }
  }
  // The network's output actually varies with the inputs (a constant would pass the equalities above).
  const auto p = operating_points(2, 9);
  EXPECT_GT(std::abs(trainer_forward(w, p[0])[0] - trainer_forward(w, p[1])[0]), 1e-3);
  RecordProperty("max_abs_diff_over_std", std::to_string(max_rel));
}

// NOx >= 0 and 0 <= soot <= 100 % at the outputs; the network's own values at NOx_net / soot_net. Networks
// whose output statistics put every prediction below, inside and above the ranges.
TEST(EmissionsNnFmu, OutputsAreLimitedToThePhysicalRanges) {
  auto shifted = [](const char* name, double nox_mean, double soot_mean) {
    nn::NetworkWeights w = make_weights(11);
    w.outputs = {{"NOx", "ppm", nox_mean, 1.0}, {"soot", "%", soot_mean, 1.0}};  // |z| << 1000 for these nets
    return write_test_weights(name, w);
  };
  struct Case {
    fs::path file;
    double nox_lo, nox_hi, soot_lo, soot_hi;  // the expected network range
  };
  const Case cases[] = {{shifted("low.weights", -5000, -1000), -1e9, 0, -1e9, 0},
                        {shifted("mid.weights", 600, 50), 0, 1e9, 0, 100},
                        {shifted("high.weights", 600, 1100), 0, 1e9, 100, 1e9}};
  for (const auto& c : cases) {
    Instance f;
    ASSERT_EQ(f.set_weights(c.file.string()), fmi2OK);
    ASSERT_EQ(f.initialize(), fmi2OK) << f.log.all();
    double t = 0;
    for (const auto& p : operating_points(5, 7)) {
      ASSERT_EQ(f.set_inputs(p), fmi2OK);
      ASSERT_EQ(f.step(t, 0.01), fmi2OK) << f.log.all();
      t += 0.01;
      const auto net = f.outputs(), y = f.physical_outputs();
      ASSERT_GT(net[0], c.nox_lo) << c.file;
      ASSERT_LT(net[0], c.nox_hi) << c.file;
      ASSERT_GT(net[1], c.soot_lo) << c.file;
      ASSERT_LT(net[1], c.soot_hi) << c.file;
      EXPECT_EQ(y[0], std::max(net[0], 0.0));
      EXPECT_EQ(y[1], std::clamp(net[1], 0.0, 100.0));
    }
  }
}

// Issue 18 item 7: the network does not extrapolate silently. Weights with the training range per input warn
// once per excursion outside it (again only after the input came back); weights without it load with a note.
TEST(EmissionsNnFmu, InputsOutsideTheTrainingRangeWarnOncePerExcursion) {
  nn::NetworkWeights w = make_weights(11);
  for (auto& in : w.inputs) {
    in.has_range = true;
    in.range_min = in.name == "u_egr" ? 0.0 : -1e6;
    in.range_max = in.name == "u_egr" ? 80.0 : 1e6;
  }
  const fs::path file = write_test_weights("ranged.weights", w);
  Instance f;
  ASSERT_EQ(f.set_weights(file.string()), fmi2OK);
  ASSERT_EQ(f.initialize(), fmi2OK) << f.log.all();
  EXPECT_FALSE(f.log.contains("stores no training input range")) << f.log.all();
  std::array<double, 10> x = operating_points(1, 3)[0];
  x[8] = 40;  // u_egr inside
  double t = 0;
  auto step = [&]() {
    ASSERT_EQ(f.set_inputs(x), fmi2OK);
    ASSERT_EQ(f.step(t, 0.01), fmi2OK) << f.log.all();
    t += 0.01;
  };
  auto warnings = [&]() {
    std::lock_guard<std::mutex> lock(f.log.mutex);
    std::size_t n = 0;
    for (const auto& e : f.log.entries) n += e.message.find("input 'u_egr' = 98") != std::string::npos;
    return n;
  };
  step();
  EXPECT_EQ(warnings(), 0u);
  x[8] = 98;
  for (int k = 0; k < 5; ++k) step();
  EXPECT_EQ(warnings(), 1u) << f.log.all();
  EXPECT_TRUE(f.log.contains("outside the training data's range 0 ... 80 %")) << f.log.all();
  x[8] = 50;
  step();
  x[8] = 98;
  step();
  EXPECT_EQ(warnings(), 2u) << f.log.all();
  // Weights written before the range was stored still load, with a note.
  Instance old;
  ASSERT_EQ(old.set_weights(weights_a().string()), fmi2OK);
  ASSERT_EQ(old.initialize(), fmi2OK) << old.log.all();
  EXPECT_TRUE(old.log.contains("stores no training input range")) << old.log.all();
}

TEST(EmissionsNnFmu, AbsolutePathOverridesTheResourceFile) {
  nn::MlpInference a = nn::MlpInference::from_file(weights_a());
  nn::MlpInference b = nn::MlpInference::from_file(weights_b());
  const auto p = operating_points(1, 13)[0];
  ASSERT_NE(library_predict(a, p), library_predict(b, p));
  {  // default parameter value: the file name in resources/
    Instance f;
    ASSERT_EQ(f.initialize(), fmi2OK) << f.log.all();
    ASSERT_EQ(f.set_inputs(p), fmi2OK);
    ASSERT_EQ(f.step(0, 0.1), fmi2OK);
    EXPECT_EQ(f.outputs(), library_predict(a, p));
  }
  {  // absolute path
    Instance f;
    ASSERT_EQ(f.set_weights(weights_b().string()), fmi2OK);
    ASSERT_EQ(f.initialize(), fmi2OK) << f.log.all();
    EXPECT_TRUE(f.log.contains(weights_b().string())) << f.log.all();
    ASSERT_EQ(f.set_inputs(p), fmi2OK);
    ASSERT_EQ(f.step(0, 0.1), fmi2OK);
    EXPECT_EQ(f.outputs(), library_predict(b, p));
  }
  {  // another relative name: looked up in resources/
    const fs::path r = temp_dir() / "resources_b";
    fs::create_directories(r);
    fs::copy_file(weights_b(), r / "other.weights", fs::copy_options::overwrite_existing);
    Instance f(r);
    ASSERT_EQ(f.set_weights("other.weights"), fmi2OK);
    ASSERT_EQ(f.initialize(), fmi2OK) << f.log.all();
    ASSERT_EQ(f.set_inputs(p), fmi2OK);
    EXPECT_EQ(f.outputs(), library_predict(b, p));
  }
}

namespace {
// Expects fmi2EnterInitializationMode to fail with a message containing every needle.
void expect_init_error(const fs::path& file, const std::vector<std::string>& needles, const fs::path& resources = resource_dir_with_a()) {
  Instance f(resources);
  if (!file.empty()) {
    ASSERT_EQ(f.set_weights(file.string()), fmi2OK);
  }
  EXPECT_EQ(f.enter(), fmi2Error) << file;
  for (const auto& n : needles) EXPECT_TRUE(f.log.contains(n)) << "missing '" << n << "' in:\n" << f.log.all();
  // The instance is in the error state: further calls answer fmi2Error, no crash.
  EXPECT_EQ(f.step(0, 0.1), fmi2Error);
}
}  // namespace

TEST(EmissionsNnFmu, BadWeightsFileIsAnErrorNamingFileAndFault) {
  const std::string good = read_file(weights_a());
  const fs::path truncated = temp_dir() / "truncated.weights";
  write_file(truncated, good.substr(0, good.size() - 1000));
  expect_init_error(truncated, {truncated.string(), "bytes present"});

  const fs::path corrupt = temp_dir() / "corrupt.weights";
  std::string c = good;
  c[c.size() - 7] ^= 0x40;
  write_file(corrupt, c);
  expect_init_error(corrupt, {corrupt.string(), "CRC"});

  const fs::path header_only = temp_dir() / "header_only.weights";
  write_file(header_only, good.substr(0, 40));
  expect_init_error(header_only, {header_only.string()});

  expect_init_error(temp_dir() / "does_not_exist.weights", {(temp_dir() / "does_not_exist.weights").string(), "no such"});
  // A relative name that is not in resources/: the message shows the resolved path.
  expect_init_error("missing.weights", {(resource_dir_with_a() / "missing.weights").string(), "no such"});
}

TEST(EmissionsNnFmu, MismatchedWeightsAreAnErrorNamingTheVariable) {
  {  // an input named differently (a user's column name kept in the file)
    nn::NetworkWeights w = make_weights(11);
    for (auto& s : w.inputs)
      if (s.name == "p_im") s.name = "MAP";
    const fs::path p = write_test_weights("renamed.weights", w);
    expect_init_error(p, {p.string(), "'p_im'", "MAP"});
  }
  {  // same name, another unit (rail pressure in bar)
    nn::NetworkWeights w = make_weights(11);
    for (auto& s : w.inputs)
      if (s.name == "p_rail") s.unit = "bar";
    const fs::path p = write_test_weights("bar.weights", w);
    expect_init_error(p, {p.string(), "'p_rail'", "bar", "MPa"});
  }
  {  // eleven inputs (trained with q_pilot kept)
    const std::vector<std::size_t> sizes = {11, 8, 2};
    nn::NetworkWeights w = nn::make_network(sizes, nn::Activation::Relu, nn::Activation::Linear);
    for (const auto& [n, u] : kInputs) w.inputs.push_back({n, u, 0, 1});
    w.inputs.push_back({"q_pilot", "mm3/stroke", 0, 1});
    w.outputs = {{"NOx", "ppm", 0, 1}, {"soot", "%", 0, 1}};
    const fs::path p = write_test_weights("eleven.weights", w);
    expect_init_error(p, {p.string(), "11 inputs", "declares 10 inputs"});
  }
  {  // an output missing
    nn::NetworkWeights w = make_weights(11);
    w.outputs[1].name = "opacity";
    const fs::path p = write_test_weights("opacity.weights", w);
    expect_init_error(p, {p.string(), "'soot'"});
  }
  {  // empty parameter
    Instance f;
    ASSERT_EQ(f.set_weights(""), fmi2OK);
    EXPECT_EQ(f.enter(), fmi2Error);
    EXPECT_TRUE(f.log.contains("'weights' is empty")) << f.log.all();
  }
}

TEST(EmissionsNnFmu, NonFiniteInputIsRefused) {
  Instance f;
  ASSERT_EQ(f.initialize(), fmi2OK);
  EXPECT_EQ(f.set("p_im", std::numeric_limits<double>::quiet_NaN()), fmi2Error);
  EXPECT_TRUE(f.log.contains("p_im")) << f.log.all();
}

namespace {
// A saved state as bytes (fmi2SerializeFMUstate), the state freed.
std::vector<char> serialize_and_free(Instance& f, fmi2FMUstate& s) {
  size_t n = 0;
  EXPECT_EQ(fmu().lib.fmi2SerializedFMUstateSize(f.c(), s, &n), fmi2OK) << f.log.all();
  std::vector<char> bytes(n);
  EXPECT_EQ(fmu().lib.fmi2SerializeFMUstate(f.c(), s, bytes.data(), n), fmi2OK) << f.log.all();
  fmu().lib.fmi2FreeFMUstate(f.c(), &s);
  return bytes;
}
// Those bytes restored into g (deserialized, set, freed): what fmi2SetFMUstate answers.
fmi2Status restore(Instance& g, const std::vector<char>& bytes) {
  fmi2FMUstate gs = nullptr;
  EXPECT_EQ(fmu().lib.fmi2DeSerializeFMUstate(g.c(), bytes.data(), bytes.size(), &gs), fmi2OK) << g.log.all();
  const fmi2Status st = fmu().lib.fmi2SetFMUstate(g.c(), gs);
  fmu().lib.fmi2FreeFMUstate(g.c(), &gs);
  return st;
}
}  // namespace

TEST(EmissionsNnFmu, FmuStateRestoresInputsAndOutputsAlsoInAFreshInstance) {
  const auto pts = operating_points(2, 17);
  Instance f;
  ASSERT_EQ(f.set_weights(weights_b().string()), fmi2OK);
  ASSERT_EQ(f.initialize(), fmi2OK);
  ASSERT_EQ(f.set_inputs(pts[0]), fmi2OK);
  ASSERT_EQ(f.step(0, 0.1), fmi2OK);
  const auto y0 = f.outputs();
  fmi2FMUstate s = nullptr;
  ASSERT_EQ(fmu().lib.fmi2GetFMUstate(f.c(), &s), fmi2OK) << f.log.all();
  ASSERT_EQ(f.set_inputs(pts[1]), fmi2OK);
  ASSERT_EQ(f.step(0.1, 0.1), fmi2OK);
  ASSERT_NE(f.outputs(), y0);
  ASSERT_EQ(fmu().lib.fmi2SetFMUstate(f.c(), s), fmi2OK) << f.log.all();
  EXPECT_EQ(f.outputs(), y0);
  ASSERT_EQ(f.step(0.1, 0.1), fmi2OK) << f.log.all();  // time restored to 0.1
  EXPECT_EQ(f.outputs(), y0);

  // Serialized, into a never-initialised instance whose resources hold other weights: the restored
  // `weights` parameter (file B) is loaded.
  const std::vector<char> bytes = serialize_and_free(f, s);
  Instance g;
  ASSERT_EQ(restore(g, bytes), fmi2OK) << g.log.all();
  EXPECT_EQ(g.outputs(), y0);
  ASSERT_EQ(g.set_inputs(pts[1]), fmi2OK);
  ASSERT_EQ(g.step(0.1, 0.1), fmi2OK) << g.log.all();
  nn::MlpInference b = nn::MlpInference::from_file(weights_b());
  EXPECT_EQ(g.outputs(), library_predict(b, pts[1]));
}

namespace {
// A network with memory that shows it: NOx = the EGR valve through a lag of 0.5 s, soot = the EGR valve itself
// (one linear layer on inputs z-scored with mean 0, std 1).
fs::path memory_weights(double tau_s = 0.5) {
  nn::NetworkWeights w = nn::make_network({11, 2}, nn::Activation::Relu, nn::Activation::Linear);
  for (const auto& [n, u] : kInputs) w.inputs.push_back({n, u, 0, 1});
  w.inputs.push_back({"u_egr_lag", "%", 0, 1});
  w.inputs.back().lag_source = "u_egr";
  w.inputs.back().lag_tau_s = tau_s;
  w.layers[0].weight[0 * 11 + 10] = 1.0f;  // NOx <- the lag
  w.layers[0].weight[1 * 11 + 8] = 1.0f;   // soot <- u_egr
  w.outputs = {{"NOx", "ppm", 0, 1}, {"soot", "%", 0, 1}};
  return write_test_weights("memory" + std::to_string(tau_s) + ".weights", w);
}
}  // namespace

TEST(EmissionsNnFmu, ANetworkWithMemoryKeepsTheLagOfItsInputsAcrossStepsAndStates) {
  const std::array<double, 10> at10 = {150, 5, 110, 900, 1500, 170, 200, 250, 10, 60};
  std::array<double, 10> at50 = at10;
  at50[8] = 50;
  Instance f;
  ASSERT_EQ(f.set_weights(memory_weights().string()), fmi2OK);
  ASSERT_EQ(f.enter(), fmi2OK) << f.log.all();
  ASSERT_EQ(f.set_inputs(at10), fmi2OK);
  ASSERT_EQ(fmu().lib.fmi2ExitInitializationMode(f.c()), fmi2OK) << f.log.all();
  EXPECT_TRUE(f.log.contains("memory of 1 input lags")) << f.log.all();
  EXPECT_NEAR(f.outputs()[0], 10.0, 1e-5) << "settled at the initial input";
  ASSERT_EQ(f.set_inputs(at50), fmi2OK);
  EXPECT_NEAR(f.outputs()[1], 50.0, 1e-5) << "the valve itself: direct feedthrough";
  EXPECT_NEAR(f.outputs()[0], 10.0, 1e-5) << "setting an input does not advance the lag";
  // The lag of the input held over each step: 50 - 40 exp(-t / 0.5), whatever the step sizes.
  double t = 0;
  for (double h : {0.01, 0.01, 0.08, 0.1, 0.3}) {
    ASSERT_EQ(f.step(t, h), fmi2OK) << f.log.all();
    t += h;
    EXPECT_NEAR(f.outputs()[0], 50.0 - 40.0 * std::exp(-t / 0.5), 1e-4) << "t = " << t;
  }
  // The state holds the lag: restored, the same steps give the same outputs, also in a fresh instance.
  fmi2FMUstate s = nullptr;
  ASSERT_EQ(fmu().lib.fmi2GetFMUstate(f.c(), &s), fmi2OK) << f.log.all();
  ASSERT_EQ(f.set_inputs(at10), fmi2OK);
  ASSERT_EQ(f.step(t, 0.2), fmi2OK);
  const auto after = f.outputs();
  ASSERT_EQ(fmu().lib.fmi2SetFMUstate(f.c(), s), fmi2OK) << f.log.all();
  EXPECT_NEAR(f.outputs()[0], 50.0 - 40.0 * std::exp(-t / 0.5), 1e-4);
  ASSERT_EQ(f.set_inputs(at10), fmi2OK);
  ASSERT_EQ(f.step(t, 0.2), fmi2OK);
  EXPECT_EQ(f.outputs(), after);
  const std::vector<char> bytes = serialize_and_free(f, s);
  Instance g;
  ASSERT_EQ(restore(g, bytes), fmi2OK) << g.log.all();
  ASSERT_EQ(g.set_inputs(at10), fmi2OK);
  ASSERT_EQ(g.step(t, 0.2), fmi2OK) << g.log.all();
  EXPECT_EQ(g.outputs(), after);
  // A state restored in a fresh instance after its weights file was replaced by one without the memory: an error
  // naming the file, not a network fed a lag it does not have.
  {
    const fs::path file = temp_dir() / "memory_then_static.weights";
    fs::copy_file(memory_weights(), file, fs::copy_options::overwrite_existing);
    Instance m;
    ASSERT_EQ(m.set_weights(file.string()), fmi2OK);
    ASSERT_EQ(m.initialize(), fmi2OK) << m.log.all();
    fmi2FMUstate ms = nullptr;
    ASSERT_EQ(fmu().lib.fmi2GetFMUstate(m.c(), &ms), fmi2OK);
    const std::vector<char> mb = serialize_and_free(m, ms);
    fs::copy_file(weights_a(), file, fs::copy_options::overwrite_existing);
    Instance h;
    EXPECT_EQ(restore(h, mb), fmi2Error);
    EXPECT_TRUE(h.log.contains("the restored state holds 1 input lags")) << h.log.all();
    EXPECT_TRUE(h.log.contains(file.string())) << h.log.all();
    fs::copy_file(memory_weights(0.7), file, fs::copy_options::overwrite_existing);  // one lag again, of 0.7 s
    Instance k;
    EXPECT_EQ(restore(k, mb), fmi2Error);
    EXPECT_TRUE(k.log.contains("the restored state's input lags are not those of the network of " + file.string())) << k.log.all();
  }
}

TEST(EmissionsNnFmu, ALagOfAnInputTheFmuDoesNotDeclareIsAnErrorNamingIt) {
  nn::NetworkWeights w = nn::make_network({12, 2}, nn::Activation::Relu, nn::Activation::Linear);
  for (const auto& [n, u] : kInputs) w.inputs.push_back({n, u, 0, 1});
  w.inputs.push_back({"q_pilot", "mm3/stroke", 0, 1});
  w.inputs.push_back({"q_pilot_lag0.3s", "mm3/stroke", 0, 1});
  w.inputs.back().lag_source = "q_pilot";
  w.inputs.back().lag_tau_s = 0.3;
  w.outputs = {{"NOx", "ppm", 0, 1}, {"soot", "%", 0, 1}};
  const fs::path p = write_test_weights("q_pilot_lag.weights", w);
  expect_init_error(p, {p.string(), "'q_pilot_lag0.3s' lags 'q_pilot', which this FMU does not declare"});
  // A declared input's name on a lag in the file (p_em as p_im lagged), the count made up by another input: refused,
  // not fed the declared p_em.
  nn::NetworkWeights v = nn::make_network({11, 2}, nn::Activation::Relu, nn::Activation::Linear);
  for (const auto& [n, u] : kInputs) v.inputs.push_back({n, u, 0, 1});
  v.inputs[6].lag_source = "p_im";
  v.inputs[6].lag_tau_s = 0.3;
  v.inputs.push_back({"q_pilot", "mm3/stroke", 0, 1});
  v.outputs = {{"NOx", "ppm", 0, 1}, {"soot", "%", 0, 1}};
  const fs::path q = write_test_weights("p_em_is_a_lag.weights", v);
  expect_init_error(q, {q.string(), "input 'p_em' is a lag of 'p_im' in the file"});
}

TEST(EmissionsNnFmu, InstancesInParallelThreadsDoNotInteract) {
  constexpr std::size_t kThreads = 4, kSteps = 150;
  std::vector<std::vector<std::array<double, 10>>> inputs;
  std::vector<std::vector<std::array<double, 2>>> expected(kThreads);
  for (std::size_t i = 0; i < kThreads; ++i) {
    inputs.push_back(operating_points(kSteps, 100 + i));
    nn::MlpInference inf = nn::MlpInference::from_file(i % 2 ? weights_b() : weights_a());
    for (const auto& p : inputs[i]) expected[i].push_back(library_predict(inf, p));
  }
  std::vector<std::vector<std::array<double, 2>>> got(kThreads);
  std::vector<std::string> errors(kThreads);
  std::vector<std::thread> threads;
  for (std::size_t i = 0; i < kThreads; ++i) {
    threads.emplace_back([&, i] {
      try {
        Instance f(resource_dir_with_a(), "nn" + std::to_string(i));
        if (i % 2 && f.set_weights(weights_b().string()) != fmi2OK) throw std::runtime_error("set weights");
        if (f.initialize() != fmi2OK) throw std::runtime_error(f.log.all());
        double t = 0;
        for (const auto& p : inputs[i]) {
          if (f.set_inputs(p) != fmi2OK || f.step(t, 0.01) != fmi2OK) throw std::runtime_error(f.log.all());
          t += 0.01;
          got[i].push_back(f.outputs());
        }
      } catch (const std::exception& e) {
        errors[i] = e.what();
      }
    });
  }
  for (auto& t : threads) t.join();
  for (std::size_t i = 0; i < kThreads; ++i) {
    EXPECT_EQ(errors[i], "") << "thread " << i;
    EXPECT_EQ(got[i], expected[i]) << "thread " << i;
  }
}

TEST(EmissionsNnFmu, PackedShippedWeightsLoadFromTheFmusOwnResources) {
  const fs::path res = fs::path(DMPC_TEST_FMU_DIR "/EmissionsNN") / "resources";
  if (!fs::exists(res / "emissions_nn.weights")) GTEST_SKIP() << "no shipped weights packed (resources/emissionsnn/)";
  nn::MlpInference inf = nn::MlpInference::from_file(res / "emissions_nn.weights");
  Instance f(res);
  ASSERT_EQ(f.initialize(), fmi2OK) << f.log.all();
  // Each point held for 20 s (a network with memory's lags settle there: the shipped 0.3 s to e^-67 of the step).
  double t = 0;
  for (const auto& p : operating_points(5, 23)) {
    ASSERT_EQ(f.set_inputs(p), fmi2OK);
    for (int k = 0; k < 200; ++k, t += 0.1) ASSERT_EQ(f.step(t, 0.1), fmi2OK) << f.log.all();
    const auto y = f.outputs(), expected = library_predict(inf, p);
    for (std::size_t o = 0; o < 2; ++o) EXPECT_NEAR(y[o], expected[o], 1e-9 * (1 + std::abs(expected[o]))) << o;
  }
}

// Issue 14 item 5: a vendor's data whose pilot quantity varies with load passes the selection rule with all
// 11 candidates. By default `train` keeps the FMU's contract (its 10 declared inputs), so the weights load in
// EmissionsNN; with --input-set selection it trains on the rule's 11, which the FMU refuses at start with a
// message naming the counts.
namespace {
void write_eleven_candidate_dataset(const fs::path& file, int n, std::uint64_t seed) {
  tr::Rng rng(seed, tr::RngStream::Synthetic);
  std::ofstream f(file);
  f << "p_rail,soi_main,q_main,q_pilot,M_e,N_e,p_im,p_em,maf,u_egr,u_vgt,NOx,soot\n";
  f << "MPa,deg,mm3/stroke,mm3/stroke,N.m,rpm,kPa,kPa,g/s,%,%,ppm,%\n";
  for (int i = 0; i < n; ++i) {
    double z[11], sum = 0;
    for (double& v : z) sum += (v = 2 * rng.uniform01() - 1);
    const double x[11] = {120 + 30 * z[0], 5 + 3 * z[1],  100 + 50 * z[2], 1.5 + 0.5 * z[3], 1000 + 500 * z[4], 1300 + 400 * z[5],
                          200 + 50 * z[6], 220 + 60 * z[7], 300 + 100 * z[8], 40 + 30 * z[9],  60 + 30 * z[10]};
    for (double v : x) f << v << ',';
    f << 600 + 80 * sum << ',' << 5 + 0.5 * sum + 0.2 * z[3] << '\n';
  }
}
}  // namespace

TEST(EmissionsNnFmu, TrainKeepsTheFmusInputContractWhenTheRuleKeepsEleven) {
  const fs::path dir = temp_dir() / "contract";
  fs::create_directories(dir);
  // Each candidate carries 1/sqrt(11) = 0.30 of the outputs' variance in r: with 400 / 800 rows its |r| is
  // 0.30 +- 0.05 (1 sd), far above the rule's 0.05 in both datasets.
  write_eleven_candidate_dataset(dir / "steady.csv", 400, 1);
  write_eleven_candidate_dataset(dir / "transient.csv", 800, 2);
  tr::TrainConfig cfg;
  cfg.steady_csv = dir / "steady.csv";
  cfg.transient_csv = dir / "transient.csv";
  cfg.hidden = {16};
  cfg.opts.epochs = 2;
  cfg.epsilon = 0.0;
  cfg.transient_split = tr::TrainConfig::TransientSplit::Random;  // no time column: independent rows
  cfg.verbose = false;
  std::ostringstream log;

  cfg.out_dir = dir / "fmu";
  const tr::TrainResult kept = tr::run_training(cfg, log);
  EXPECT_EQ(kept.selection.kept.size(), 11u) << "the rule alone keeps the varying pilot too";
  std::vector<std::string> declared;
  for (const auto& [name, unit] : kInputs) declared.push_back(name);
  EXPECT_EQ(kept.inputs, declared);
  EXPECT_NE(kept.inputs_basis.find("would keep 11 (adding q_pilot)"), std::string::npos) << kept.inputs_basis;
  EXPECT_NE(log.str().find("would keep 11 (adding q_pilot)"), std::string::npos) << log.str();
  {
    Instance f;
    ASSERT_EQ(f.set_weights(fs::absolute(kept.weights).string()), fmi2OK);
    EXPECT_EQ(f.initialize(), fmi2OK) << f.log.all();
  }

  cfg.out_dir = dir / "selection";
  cfg.input_set = tr::TrainConfig::InputSet::Selection;
  const tr::TrainResult rule = tr::run_training(cfg, log);
  EXPECT_EQ(rule.inputs.size(), 11u);
  EXPECT_NE(log.str().find("that FMU will refuse these weights"), std::string::npos) << log.str();
  {
    Instance f;
    ASSERT_EQ(f.set_weights(fs::absolute(rule.weights).string()), fmi2OK);
    EXPECT_NE(f.initialize(), fmi2OK);
    EXPECT_NE(f.log.all().find("11 inputs"), std::string::npos) << f.log.all();
  }

  // Data without one of the FMU's inputs: a clear error naming it, not a network the FMU refuses.
  cfg.input_set = tr::TrainConfig::InputSet::Contract;
  cfg.candidates = {"p_rail", "soi_main", "q_main", "q_pilot", "M_e", "N_e", "p_im", "p_em", "u_egr", "u_vgt"};
  try {
    tr::run_training(cfg, log);
    ADD_FAILURE() << "expected an error for the missing maf";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("the EmissionsNN FMU's input 'maf' is not among the candidates"), std::string::npos)
        << e.what();
  }
}

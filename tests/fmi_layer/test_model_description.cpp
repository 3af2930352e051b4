// Every project FMU's generated modelDescription.xml: valid against the official FMI 2.0 XSD,
// free of the semantic errors a strict importer reports, and consistent with its binary.
#include <fstream>
#include <set>

#include "dieselmpc/md/model_description.hpp"
#include "dieselmpc/md/units.hpp"
#include "dieselmpc/md/xml_io.hpp"
#include "test_support.hpp"

namespace fmi_layer_test {
namespace {

namespace md = dieselmpc::md;

std::filesystem::path schema_file() {
  return std::filesystem::path(kSharedDir) / "fmi2-schema" / "fmi2ModelDescription.xsd";
}

TEST(ModelDescriptions, ValidAgainstTheOfficialSchema) {
  if (!std::filesystem::exists(schema_file()))
    GTEST_SKIP() << "FMI 2.0 schema not found at " << schema_file()
                 << " (set the CMake cache variable DIESELMPC_SHARED_DIR to the shared/ folder)";
  for (const auto& f : kProjectFmus) {
    const auto file = std::filesystem::path(f.unpacked_dir) / "modelDescription.xml";
    const auto errors = md::validate_against_schema(file, schema_file());
    std::string all;
    for (const auto& e : errors) all += e + "\n";
    EXPECT_TRUE(errors.empty()) << f.name << ":\n" << all;
  }
}

TEST(ModelDescriptions, SchemaValidationCanFail) {
  if (!std::filesystem::exists(schema_file())) GTEST_SKIP() << "FMI 2.0 schema not found at " << schema_file();
  std::filesystem::create_directories(kTempDir);
  const auto bad = std::filesystem::path(kTempDir) / "bad_md.xml";
  {
    std::ofstream o(bad);
    o << "<?xml version=\"1.0\"?>\n<fmiModelDescription fmiVersion=\"2.0\" modelName=\"x\" guid=\"g\">\n"
         "  <ModelVariables><ScalarVariable name=\"a\"><Real/></ScalarVariable></ModelVariables>\n"
         "  <ModelStructure/>\n</fmiModelDescription>\n";
  }
  const auto errors = md::validate_against_schema(bad, schema_file());
  ASSERT_FALSE(errors.empty());
  EXPECT_NE(errors.front().find("valueReference"), std::string::npos) << errors.front();
  EXPECT_NE(errors.front().find(":3:"), std::string::npos) << "errors carry the line: " << errors.front();
}

TEST(ModelDescriptions, NoSemanticFindings) {
  for (const auto& f : kProjectFmus) {
    const auto d = md::parse_model_description_file(std::filesystem::path(f.unpacked_dir) / "modelDescription.xml");
    const auto findings = md::check_semantics(d);
    EXPECT_TRUE(findings.empty()) << f.name << ":\n" << md::format_findings(findings);
    ASSERT_TRUE(d.co_simulation.has_value()) << f.name;
    EXPECT_EQ(d.co_simulation->model_identifier, f.model_identifier);
    EXPECT_EQ(d.model_name, f.name);
    EXPECT_FALSE(d.has_model_exchange);
    // The flags the adapter really implements (the checklist's importer expectations).
    EXPECT_FALSE(d.co_simulation->needs_execution_tool);
    EXPECT_FALSE(d.co_simulation->can_be_instantiated_only_once_per_process);
    EXPECT_FALSE(d.co_simulation->can_interpolate_inputs);
    EXPECT_EQ(d.co_simulation->max_output_derivative_order, 0);
    EXPECT_FALSE(d.co_simulation->provides_directional_derivative);
    EXPECT_FALSE(d.co_simulation->can_run_asynchronuously);
    // Standard log categories, every one of them.
    std::set<std::string> cats;
    for (const auto& [n, desc] : d.log_categories) cats.insert(n);
    for (const char* c : {"logEvents", "logStatusWarning", "logStatusDiscard", "logStatusError",
                          "logStatusFatal", "logStatusPending", "logAll"})
      EXPECT_TRUE(cats.count(c)) << f.name << " lacks log category " << c;
    // Every unit definition has a BaseUnit equal to the project's unit table.
    for (const auto& u : d.unit_definitions) {
      const auto known = md::known_unit(u.name);
      ASSERT_TRUE(known && u.base_unit) << f.name << ": unit " << u.name;
      EXPECT_EQ(u.base_unit->factor, known->base_unit->factor) << u.name;
    }
  }
}

TEST(ModelDescriptions, GuidMatchesTheBinary) {
  for (const auto& f : kProjectFmus) {
    const auto d = md::parse_model_description_file(std::filesystem::path(f.unpacked_dir) / "modelDescription.xml");
    Fmi2Library lib(std::string(f.unpacked_dir) + "/binaries/linux64/" + f.model_identifier + ".so");
    LogSink sink;
    auto cb = callbacks_for(&sink);
    const std::string uri = "file://" + std::string(f.unpacked_dir) + "/resources";
    fmi2Component c = lib.fmi2Instantiate("guid_check", fmi2CoSimulation, d.guid.c_str(), uri.c_str(), &cb,
                                          fmi2False, fmi2False);
    EXPECT_NE(c, nullptr) << f.name << ": the binary refuses its own model description's GUID\n" << sink.all();
    if (c) lib.fmi2FreeInstance(c);
  }
}

TEST(ModelDescriptions, FixtureStructure) {
  const auto& d = fixture_md();
  // Hand-derived from the fixture's declaration (tests/fmi_layer/fixture/first_order_lag.cpp).
  ASSERT_EQ(d.variables.size(), 13u);
  auto index_of = [&](const std::string& n) {
    for (std::size_t i = 0; i < d.variables.size(); ++i)
      if (d.variables[i].name == n) return static_cast<unsigned>(i + 1);
    return 0u;
  };
  ASSERT_EQ(d.outputs.size(), 3u);
  EXPECT_EQ(d.outputs[0].index, index_of("y"));
  ASSERT_TRUE(d.outputs[0].dependencies.has_value());
  EXPECT_TRUE(d.outputs[0].dependencies->empty()) << "y is a state: no direct feedthrough";
  EXPECT_EQ(d.outputs[1].index, index_of("y_ff"));
  EXPECT_EQ(*d.outputs[1].dependencies, std::vector<unsigned>{index_of("u")});
  ASSERT_EQ(d.initial_unknowns.size(), 5u);  // 3 outputs + 2 calculated parameters
  EXPECT_EQ(d.initial_unknowns[3].index, index_of("gain_scale"));
  // Units: "ms" carries its display unit "s" with factor 1e-3 (s = 0.001 * ms).
  bool found_ms = false;
  for (const auto& u : d.unit_definitions) {
    if (u.name != "ms") continue;
    found_ms = true;
    ASSERT_EQ(u.display_units.size(), 1u);
    EXPECT_EQ(u.display_units[0].name, "s");
    EXPECT_DOUBLE_EQ(u.display_units[0].factor, 1e-3);
    EXPECT_EQ(u.base_unit->s, 1);
  }
  EXPECT_TRUE(found_ms);
  // The declared type carries the unit of T.
  const auto& T = d.variables[index_of("T") - 1];
  EXPECT_EQ(T.declared_type, "Time_s");
  EXPECT_TRUE(T.unit.empty());
  EXPECT_EQ(*T.start, "1");
  EXPECT_EQ(d.default_experiment->stop_time, 10.0);
}

TEST(UnitTable, FactorsAgainstHandValues) {
  auto f = [](const char* n) { return md::known_unit(n)->base_unit->factor; };
  EXPECT_DOUBLE_EQ(f("rpm"), 2.0 * 3.14159265358979323846 / 60.0);  // 1 rpm = 0.10472 rad/s
  EXPECT_DOUBLE_EQ(f("kPa"), 1000.0);
  EXPECT_DOUBLE_EQ(f("MPa"), 1e6);
  EXPECT_DOUBLE_EQ(f("g/s"), 1e-3);
  EXPECT_DOUBLE_EQ(f("mg/stroke"), 1e-6);
  EXPECT_DOUBLE_EQ(f("mm3/stroke"), 1e-9);
  EXPECT_DOUBLE_EQ(f("deg"), 3.14159265358979323846 / 180.0);
  EXPECT_DOUBLE_EQ(f("%"), 0.01);
  EXPECT_DOUBLE_EQ(f("ppm"), 1e-6);
  EXPECT_DOUBLE_EQ(f("g/kWh"), 1e-3 / 3.6e6);
  EXPECT_EQ(md::known_unit("degC")->base_unit->offset, 273.15);
  EXPECT_EQ(md::known_unit("N.m")->base_unit->kg, 1);
  EXPECT_EQ(md::known_unit("N.m")->base_unit->m, 2);
  EXPECT_EQ(md::known_unit("N.m")->base_unit->s, -2);
  EXPECT_FALSE(md::known_unit("furlong/fortnight").has_value());
}

}  // namespace
}  // namespace fmi_layer_test

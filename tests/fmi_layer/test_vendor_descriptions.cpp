// The parser, the semantic checker and the schema validator on hand-written third-party style
// model descriptions (tests/fixtures: Gain, Integrator, Failer), mutated one rule at a time. These
// cases came with the master's importer, which now uses this layer; the checks are on rule ids
// (what `dieselmpc check` prints in brackets and what the importer's leniency decides on).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>

#include "dieselmpc/md/model_description.hpp"
#include "dieselmpc/md/xml_io.hpp"
#include "fmi_layer_config.hpp"

namespace fmi_layer_test {
namespace {

namespace fs = std::filesystem;
using namespace dieselmpc::md;

fs::path vendor_fixture(const std::string& name) {
  return fs::path(kVendorFixtureDir) / name / "modelDescription.xml";
}

std::string read_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + p.string());
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void write_file(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary) << text;
}

// `from` must occur, so that a test cannot silently stop mutating anything.
std::string replace(std::string s, const std::string& from, const std::string& to) {
  const auto pos = s.find(from);
  if (pos == std::string::npos) throw std::runtime_error("'" + from + "' not found");
  return s.replace(pos, from.size(), to);
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

std::vector<std::string> rules_failed(const std::string& xml) {
  auto md = parse_model_description_string(xml, "md.xml");
  std::vector<std::string> rules;
  for (const auto& p : check_semantics(md))
    if (p.severity == Finding::Severity::error) rules.push_back(p.rule + ": " + p.message);
  return rules;
}

bool has_rule(const std::vector<std::string>& rules, const std::string& rule) {
  for (const auto& r : rules)
    if (r.rfind(rule + ":", 0) == 0) return true;
  return false;
}

}  // namespace

// ---------------------------------------------------------------- parser

TEST(VendorModelDescription, ParsesTheFixture) {
  auto md = parse_model_description_file(vendor_fixture("gain"));
  EXPECT_EQ(md.guid, "{6f1c9a52-0d4b-4f7e-9a3e-gain00000001}");
  ASSERT_TRUE(md.co_simulation);
  EXPECT_EQ(md.co_simulation->model_identifier, "Gain");
  EXPECT_TRUE(md.co_simulation->can_get_and_set_fmu_state);
  ASSERT_EQ(md.variables.size(), 3u);
  EXPECT_EQ(md.find("k")->start.value(), "2");
  EXPECT_EQ(md.find("y")->causality, "output");
  ASSERT_EQ(md.outputs.size(), 1u);
  EXPECT_EQ((*md.outputs[0].dependencies)[0], 1u);
  EXPECT_EQ(md.default_experiment->step_size.value(), 0.1);
  EXPECT_TRUE(check_semantics(md).empty());
}

TEST(VendorModelDescription, MalformedXmlNamesTheLine) {
  std::string xml = read_file(vendor_fixture("gain"));
  xml = replace(xml, "</ModelVariables>", "</ModelVariable>");
  auto msg = error_of([&] { parse_model_description_string(xml, "broken.xml"); });
  EXPECT_NE(msg.find("broken.xml:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("malformed XML"), std::string::npos) << msg;
  EXPECT_NE(msg.find("ModelVariable"), std::string::npos) << msg;
}

TEST(VendorModelDescription, ExternalEntityIsNeverResolved) {
  const fs::path dir = fs::path(kTempDir) / "xxe";
  write_file(dir / "secret.txt", "TOP-SECRET-CONTENT");
  std::string xml = read_file(vendor_fixture("gain"));
  xml = replace(xml, "<fmiModelDescription",
                "<!DOCTYPE fmiModelDescription [<!ENTITY xxe SYSTEM \"file://" + (dir / "secret.txt").string() +
                    "\">]>\n<fmiModelDescription");
  xml = replace(xml, "description=\"Static gain y = k*u\"", "description=\"&xxe;\"");
  std::string msg;
  try {
    auto md = parse_model_description_string(xml, "xxe.xml");
    msg = "parsed, description = " + md.description;
  } catch (const ParseError& e) {
    msg = e.what();
  }
  EXPECT_EQ(msg.find("TOP-SECRET-CONTENT"), std::string::npos) << msg;
  EXPECT_NE(msg.find("xxe.xml:"), std::string::npos) << msg;  // refused (libxml2 or our DOCTYPE rule), never parsed
  // Declared but unused, or used only as a parameter entity: the DOCTYPE itself is refused.
  std::string unused = replace(xml, "description=\"&xxe;\"", "description=\"x\"");
  auto m2 = [&] {
    try {
      parse_model_description_string(unused, "xxe2.xml");
    } catch (const ParseError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  }();
  EXPECT_NE(m2.find("DOCTYPE"), std::string::npos) << m2;
}

TEST(VendorModelDescription, RequiredStructure) {
  std::string xml = read_file(vendor_fixture("gain"));
  EXPECT_NE(error_of([&] { parse_model_description_string(replace(xml, "fmiVersion=\"2.0\"", "fmiVersion=\"3.0\""), "a"); })
                .find("only FMI 2.0"),
            std::string::npos);
  EXPECT_NE(error_of([&] { parse_model_description_string(replace(xml, "valueReference=\"1\"", "valueReference=\"x\""), "a"); })
                .find("valueReference"),
            std::string::npos);
  EXPECT_NE(error_of([&] { parse_model_description_string(replace(xml, "<fmiModelDescription", "<fmiModelDescriptio"), "a"); }),
            "");
}

// ---------------------------------------------------------------- rule ids

class SemanticRules : public ::testing::Test {
 protected:
  std::string xml = read_file(vendor_fixture("gain"));
};

TEST_F(SemanticRules, CausalityVariability) {
  auto r = rules_failed(replace(xml, "causality=\"parameter\" variability=\"fixed\"", "causality=\"parameter\" variability=\"continuous\""));
  EXPECT_TRUE(has_rule(r, "causality-variability")) << testing::PrintToString(r);
  r = rules_failed(replace(xml, "causality=\"input\" variability=\"continuous\"", "causality=\"input\" variability=\"fixed\""));
  EXPECT_TRUE(has_rule(r, "causality-variability")) << testing::PrintToString(r);
}

TEST_F(SemanticRules, InitialCombinations) {
  auto r = rules_failed(replace(xml, "causality=\"input\" variability=\"continuous\"", "causality=\"input\" variability=\"continuous\" initial=\"exact\""));
  EXPECT_TRUE(has_rule(r, "initial")) << testing::PrintToString(r);
  r = rules_failed(replace(xml, "variability=\"fixed\" initial=\"exact\"", "variability=\"fixed\" initial=\"calculated\""));
  EXPECT_TRUE(has_rule(r, "initial")) << testing::PrintToString(r);
}

TEST_F(SemanticRules, StartValues) {
  auto r = rules_failed(replace(xml, "<Real unit=\"1\" start=\"2\"/>", "<Real unit=\"1\"/>"));
  EXPECT_TRUE(has_rule(r, "start-required")) << testing::PrintToString(r);
  r = rules_failed(replace(xml, "initial=\"calculated\"><Real unit=\"m/s\"/>", "initial=\"calculated\"><Real unit=\"m/s\" start=\"1\"/>"));
  EXPECT_TRUE(has_rule(r, "start-forbidden")) << testing::PrintToString(r);
  r = rules_failed(replace(xml, "start=\"2\"", "start=\"two\""));
  EXPECT_TRUE(has_rule(r, "start-type")) << testing::PrintToString(r);
}

TEST_F(SemanticRules, NamesUnitsTypes) {
  auto r = rules_failed(replace(xml, "name=\"k\"", "name=\"u\""));
  EXPECT_TRUE(has_rule(r, "name-unique")) << testing::PrintToString(r);
  r = rules_failed(replace(xml, "<Real unit=\"1\" start=\"2\"/>", "<Real unit=\"furlong\" start=\"2\"/>"));
  EXPECT_TRUE(has_rule(r, "unit-defined")) << testing::PrintToString(r);
  r = rules_failed(replace(xml, "<Real unit=\"1\" start=\"2\"/>", "<Integer start=\"2\"/>"));
  EXPECT_TRUE(r.empty()) << testing::PrintToString(r);  // fixed Integer parameter is fine
  r = rules_failed(replace(xml, "<Real unit=\"m/s\" start=\"0\"/>", "<Integer start=\"0\"/>"));
  EXPECT_TRUE(has_rule(r, "continuous-real")) << testing::PrintToString(r);
}

TEST_F(SemanticRules, ModelStructure) {
  auto r = rules_failed(replace(xml, "<Outputs><Unknown index=\"3\" dependencies=\"1\" dependenciesKind=\"dependent\"/></Outputs>", ""));
  EXPECT_TRUE(has_rule(r, "model-structure")) << testing::PrintToString(r);
  r = rules_failed(replace(xml, "<InitialUnknowns><Unknown index=\"3\" dependencies=\"1 2\"/></InitialUnknowns>", "<InitialUnknowns/>"));
  EXPECT_TRUE(has_rule(r, "model-structure")) << testing::PrintToString(r);
  r = rules_failed(replace(xml, "dependencies=\"1\" dependenciesKind=\"dependent\"", "dependencies=\"1\" dependenciesKind=\"dependent fixed\""));
  EXPECT_TRUE(has_rule(r, "dependencies")) << testing::PrintToString(r);
  // k is a parameter, not an input: FMI 2.0 does not forbid it (the Reference FMUs do it), a warning only.
  r = rules_failed(replace(xml, "dependencies=\"1\" dependenciesKind", "dependencies=\"2\" dependenciesKind"));
  EXPECT_FALSE(has_rule(r, "dependencies")) << testing::PrintToString(r);
  r = rules_failed(replace(xml, "<Unknown index=\"3\" dependencies=\"1\"", "<Unknown index=\"9\" dependencies=\"1\""));
  EXPECT_TRUE(has_rule(r, "model-structure")) << testing::PrintToString(r);
}

TEST_F(SemanticRules, InitialUnknownsDependOnKnownsOnly) {
  // y (index 3, calculated) is not known in Initialization Mode: an InitialUnknown cannot depend on it.
  auto r = rules_failed(replace(xml, "<InitialUnknowns><Unknown index=\"3\" dependencies=\"1 2\"/>",
                                "<InitialUnknowns><Unknown index=\"3\" dependencies=\"1 3\"/>"));
  EXPECT_TRUE(has_rule(r, "dependencies")) << testing::PrintToString(r);
}

// ---------------------------------------------------------------- schema

TEST(VendorSchema, FixturesValidAgainstTheOfficialSchema) {
  fs::path xsd = fs::path(kSharedDir) / "fmi2-schema/fmi2ModelDescription.xsd";
  if (!fs::exists(xsd)) GTEST_SKIP() << "FMI 2.0 schema not found at " << xsd;
  for (const char* f : {"gain", "integrator", "failer"})
    EXPECT_TRUE(validate_against_schema(vendor_fixture(f), xsd).empty()) << f;
  const fs::path bad = fs::path(kTempDir) / "vendor_bad.xml";
  write_file(bad, replace(read_file(vendor_fixture("gain")), "causality=\"input\"", "causality=\"sideways\""));
  auto errs = validate_against_schema(bad, xsd);
  ASSERT_FALSE(errs.empty());
  EXPECT_NE(errs[0].find("sideways"), std::string::npos) << errs[0];
}

}  // namespace fmi_layer_test

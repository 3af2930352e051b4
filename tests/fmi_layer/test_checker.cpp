// The semantic checker must catch what strict importers reject. A hand-written valid model
// description is mutated one rule at a time; each mutation must produce the expected finding.
#include "dieselmpc/md/model_description.hpp"
#include "dieselmpc/md/xml_io.hpp"
#include "test_support.hpp"

namespace fmi_layer_test {
namespace {

namespace md = dieselmpc::md;

// Written by hand from the FMI 2.0 standard (not by the generator).
const char* kValid = R"(<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Hand" guid="{hand}" generationDateAndTime="2024-05-01T08:30:00Z">
  <CoSimulation modelIdentifier="Hand" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions>
    <Unit name="kPa"><BaseUnit kg="1" m="-1" s="-2" factor="1000"/><DisplayUnit name="bar" factor="0.01"/></Unit>
    <Unit name="K"><BaseUnit K="1"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Temperature"><Real unit="K" min="0"/></SimpleType>
  </TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="p_amb" valueReference="0" causality="parameter" variability="fixed">
      <Real unit="kPa" displayUnit="bar" start="101.3" min="50" max="120"/></ScalarVariable>
    <ScalarVariable name="T_in" valueReference="1" causality="input">
      <Real declaredType="Temperature" start="300"/></ScalarVariable>
    <ScalarVariable name="p_out" valueReference="2" causality="output">
      <Real unit="kPa"/></ScalarVariable>
    <ScalarVariable name="count" valueReference="0" causality="output" variability="discrete">
      <Integer/></ScalarVariable>
    <ScalarVariable name="k" valueReference="3" causality="calculatedParameter" variability="fixed">
      <Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="3" dependencies="2" dependenciesKind="dependent"/>
      <Unknown index="4" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="3" dependencies="1 2" dependenciesKind="dependent dependent"/>
      <Unknown index="4"/>
      <Unknown index="5"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
)";

md::ModelDescription valid() { return md::parse_model_description_string(kValid, "hand.xml"); }

// True when some finding's text contains `needle`.
bool finds(const md::ModelDescription& d, const std::string& needle) {
  for (const auto& f : md::check_semantics(d))
    if ((f.where + ": " + f.message).find(needle) != std::string::npos) return true;
  return false;
}

TEST(SemanticChecker, HandWrittenValidDescriptionIsClean) {
  const auto d = valid();
  const auto findings = md::check_semantics(d);
  EXPECT_TRUE(findings.empty()) << md::format_findings(findings);
  EXPECT_EQ(d.variables[0].line, 12) << "the parser records source lines";
}

TEST(SemanticChecker, IllegalCombination) {
  auto d = valid();
  d.variables[1].variability = "fixed";  // input + fixed
  EXPECT_TRUE(finds(d, "'T_in' (index 2, line 14): causality=input variability=fixed"));
  d = valid();
  d.variables[2].initial = "exact";  // output continuous exact is legal...
  d.variables[2].start = "1";
  EXPECT_FALSE(finds(d, "not a legal"));
  d = valid();
  d.variables[0].variability = "continuous";  // parameter + continuous
  EXPECT_TRUE(finds(d, "not a legal FMI 2.0 combination"));
}

TEST(SemanticChecker, OnlyRealMayBeContinuous) {
  auto d = valid();
  d.variables[3].variability = "";  // Integer, variability defaults to continuous
  EXPECT_TRUE(finds(d, "only Real variables may be continuous"));
}

TEST(SemanticChecker, StartValueRules) {
  auto d = valid();
  d.variables[1].start.reset();
  EXPECT_TRUE(finds(d, "a start value is required (causality=input)"));
  d = valid();
  d.variables[0].start.reset();
  EXPECT_TRUE(finds(d, "a start value is required (initial=exact)"));
  d = valid();
  d.variables[2].start = "3";
  EXPECT_TRUE(finds(d, "a start value is not allowed (initial=calculated)"));
  d = valid();
  d.variables[0].start = "130";
  EXPECT_TRUE(finds(d, "outside [min, max]"));
  d = valid();
  d.variables[0].start = "abc";
  EXPECT_TRUE(finds(d, "is not a number"));
}

TEST(SemanticChecker, Units) {
  auto d = valid();
  d.variables[2].unit = "psi";
  EXPECT_TRUE(finds(d, "unit 'psi' is not defined"));
  d = valid();
  d.type_definitions[0].unit = "degF";  // reached through the declared type
  EXPECT_TRUE(finds(d, "unit 'degF' is not defined"));
  d = valid();
  d.variables[0].display_unit = "psi";
  EXPECT_TRUE(finds(d, "displayUnit 'psi' is not a DisplayUnit of unit 'kPa'"));
  d = valid();
  d.unit_definitions[1].base_unit.reset();
  const auto f = md::check_semantics(d);
  EXPECT_FALSE(md::has_errors(f));
  EXPECT_TRUE(finds(d, "has no BaseUnit"));
  d = valid();
  d.variables[1].declared_type = "Pressure";
  EXPECT_TRUE(finds(d, "declaredType 'Pressure' is not in TypeDefinitions"));
}

TEST(SemanticChecker, ModelStructureOutputs) {
  auto d = valid();
  d.outputs.pop_back();
  EXPECT_TRUE(finds(d, "missing Unknown for 'count'"));
  d = valid();
  std::swap(d.outputs[0], d.outputs[1]);
  EXPECT_TRUE(finds(d, "not in ascending index order"));
  d = valid();
  d.outputs.push_back({1, std::nullopt, {}, 0});
  EXPECT_TRUE(finds(d, "'p_amb' (index 1) must not be listed here"));
  d = valid();
  d.outputs[0].dependencies_kind = std::vector<std::string>{"dependent", "dependent"};
  EXPECT_TRUE(finds(d, "dependencies has 1 entries but dependenciesKind has 2"));
  d = valid();
  d.outputs[0].dependencies = std::vector<unsigned>{1};  // a parameter is no Known, but FMI 2.0 does not forbid it
  EXPECT_TRUE(finds(d, "depends on parameter 'p_amb'"));
  EXPECT_FALSE(md::has_errors(md::check_semantics(d))) << md::format_findings(md::check_semantics(d));
  d = valid();
  d.outputs[0].dependencies = std::vector<unsigned>{4};  // another output is neither Known nor parameter
  EXPECT_TRUE(finds(d, "neither an input"));
  EXPECT_TRUE(md::has_errors(md::check_semantics(d)));
  d = valid();
  d.outputs[0].index = 42;
  EXPECT_TRUE(finds(d, "not a ScalarVariable index"));
}

TEST(SemanticChecker, ModelStructureInitialUnknowns) {
  auto d = valid();
  d.initial_unknowns.pop_back();
  EXPECT_TRUE(finds(d, "InitialUnknowns: missing Unknown for 'k'"));
  d = valid();
  d.initial_unknowns.push_back(d.initial_unknowns.back());
  EXPECT_TRUE(finds(d, "listed twice"));
  d = valid();
  d.initial_unknowns[0].dependencies_kind = std::vector<std::string>{"fixed", "dependent"};
  EXPECT_TRUE(finds(d, "only dependenciesKind \"dependent\" or \"constant\", not \"fixed\""));
  d = valid();
  d.variables[0].initial = "";  // still exact by default: a Known
  EXPECT_FALSE(finds(d, "not a Known"));
  d.initial_unknowns[0].dependencies = std::vector<unsigned>{1, 5};  // k is calculated
  EXPECT_TRUE(finds(d, "depends on 'k', which is not a Known of Initialization Mode"));
}

TEST(SemanticChecker, HeaderAndCapabilities) {
  auto d = valid();
  d.generation_date_and_time = "01.05.2024 08:30";
  EXPECT_TRUE(finds(d, "is not an xs:dateTime"));
  d = valid();
  d.co_simulation->model_identifier = "my-fmu";
  EXPECT_TRUE(finds(d, "is not a C identifier"));
  d = valid();
  d.co_simulation->can_serialize_fmu_state = true;
  EXPECT_TRUE(finds(d, "requires canGetAndSetFMUstate"));
  d = valid();
  d.fmi_version = "3.0";
  EXPECT_TRUE(finds(d, "fmiVersion"));
  d = valid();
  d.variables[4].name = "p_out";
  EXPECT_TRUE(finds(d, "name is not unique"));
  d = valid();
  d.variable_naming_convention = "structured";
  d.variables[4].name = "9lives";
  EXPECT_TRUE(finds(d, "structured naming convention"));
  d.variables[4].name = "engine.cyl[2].p";
  EXPECT_FALSE(finds(d, "structured naming convention"));
  d = valid();
  d.variables[3].value_reference = 0;  // Integer 0 and Real 0 may coexist: different types
  EXPECT_TRUE(md::check_semantics(d).empty());
  d.variables[2].value_reference = 0;  // Real alias of the parameter p_amb
  EXPECT_TRUE(finds(d, "value reference 0 is also used by 'p_amb'"));
}

TEST(XmlParser, ErrorsNameFileAndLine) {
  try {
    md::parse_model_description_string("<?xml version=\"1.0\"?>\n<fmiModelDescription>\n<oops>\n",
                                       "broken.xml");
    FAIL() << "malformed XML must throw";
  } catch (const md::ParseError& e) {
    EXPECT_NE(std::string(e.what()).find("broken.xml:"), std::string::npos) << e.what();
  }
  try {
    md::parse_model_description_string(
        "<fmiModelDescription fmiVersion=\"2.0\"><ModelVariables>\n"
        "<ScalarVariable name=\"a\" valueReference=\"0\"><Real start=\"1\" min=\"x\"/></ScalarVariable>"
        "</ModelVariables></fmiModelDescription>",
        "attr.xml");
    FAIL() << "a non-numeric min must throw";
  } catch (const md::ParseError& e) {
    EXPECT_NE(std::string(e.what()).find("attr.xml:2: attribute min=\"x\""), std::string::npos) << e.what();
  }
  EXPECT_THROW(md::parse_model_description_file("/nonexistent/modelDescription.xml"), md::ParseError);
}

}  // namespace
}  // namespace fmi_layer_test

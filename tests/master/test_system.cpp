#include <gtest/gtest.h>

#include <functional>

#include "fmu_builder.hpp"
#include "dieselmpc/md/xml_io.hpp"
#include "ssd_text.hpp"
#include "dieselmpc/system/system.hpp"

using namespace dieselmpc::master;
using namespace dmpc_test;

namespace {

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

// A scratch folder with the fixture FMUs copied in, so .ssd sources are relative.
struct SystemDir : Scratch {
  SystemDir() {
    for (const char* f : {"Gain.fmu", "Integrator.fmu", "Failer.fmu"}) fs::copy_file(fixture(f), path() / f);
  }
  fs::path ssd(const std::string& text, const std::string& name = "s.ssd") const {
    write_file(path() / name, text);
    return path() / name;
  }
};

const std::string kChain = ssd_component("gain", "Gain.fmu") + ssd_component("integrator", "Integrator.fmu");

}  // namespace

TEST(MasterSsp, FixtureSystemParsesAndValidates) {
  auto spec = parse_ssd(fixture("gain_integrator.ssd"));
  EXPECT_EQ(spec.name, "gain_integrator");
  ASSERT_EQ(spec.components.size(), 2u);
  EXPECT_EQ(spec.components[0].source, fixture_dir() / "Gain.fmu");
  ASSERT_EQ(spec.connections.size(), 3u);
  EXPECT_EQ(spec.connections[0].start_element, "");
  EXPECT_EQ(spec.step_size.value(), 0.1);
  EXPECT_EQ(spec.stop_time.value(), 1.0);
  ASSERT_EQ(spec.components[0].parameters.size(), 1u);
  EXPECT_EQ(spec.components[0].parameters[0].name, "k");
  EXPECT_EQ(spec.components[0].parameters[0].value, "2");
  EXPECT_NE(spec.components[0].parameters[0].origin.find("gain.ssv:"), std::string::npos);
}

TEST(MasterSsp, TestFilesValidateAgainstTheSspSchema) {
  fs::path dir = shared_dir() / "ssp-schema";
  if (!fs::exists(dir / "SystemStructureDescription.xsd")) GTEST_SKIP() << "SSP 1.0 schema not found in " << dir;
  EXPECT_TRUE(dieselmpc::md::validate_against_schema(fixture("gain_integrator.ssd"), dir / "SystemStructureDescription.xsd").empty());
  EXPECT_TRUE(dieselmpc::md::validate_against_schema(fixture("gain.ssv"), dir / "SystemStructureParameterValues.xsd").empty());
  // The generated test systems too.
  SystemDir d;
  auto p = d.ssd(ssd_system(ssd_input("v"), kChain,
                            ssd_connection("v", "gain.u") +
                                ssd_connection("gain.y", "integrator.u", "<ssc:LinearTransformation factor=\"0.5\" offset=\"1\"/>")));
  auto errs = dieselmpc::md::validate_against_schema(p, dir / "SystemStructureDescription.xsd");
  EXPECT_TRUE(errs.empty()) << testing::PrintToString(errs);
}

TEST(MasterSystem, LoadsTheFixtureSystem) {
  System sys = load_ssd(fixture("gain_integrator.ssd"));
  ASSERT_EQ(sys.components().size(), 2u);
  ASSERT_EQ(sys.connections().size(), 3u);
  EXPECT_EQ(sys.inputs().size(), 1u);
  EXPECT_EQ(sys.outputs().size(), 1u);
  EXPECT_EQ(sys.gauss_seidel_order(), (std::vector<std::size_t>{0, 1}));
  ASSERT_EQ(sys.parameters().size(), 1u);
  EXPECT_EQ(sys.parameters()[0].variable->name, "k");
}

TEST(MasterSystem, GaussSeidelOrderFollowsTheConnections) {
  SystemDir d;
  // Declared downstream-first: the order must still put the gain (upstream) first.
  auto p = d.ssd(ssd_system(ssd_input("v"), ssd_component("integrator", "Integrator.fmu") + ssd_component("gain", "Gain.fmu"),
                            ssd_connection("v", "gain.u") + ssd_connection("gain.y", "integrator.u")));
  System sys = load_ssd(p);
  EXPECT_EQ(sys.gauss_seidel_order(), (std::vector<std::size_t>{1, 0}));
  // A feedback loop through the integrator (no feedthrough) is not algebraic; the integrator steps first.
  auto q = d.ssd(ssd_system("", ssd_component("gain", "Gain.fmu") + ssd_component("integrator", "Integrator.fmu"),
                            ssd_connection("gain.y", "integrator.u") + ssd_connection("integrator.x", "gain.u", "<ssc:LinearTransformation factor=\"1\"/>")),
                 "loop.ssd");
  System loop = load_ssd(q);
  EXPECT_EQ(loop.gauss_seidel_order(), (std::vector<std::size_t>{1, 0}));
}

TEST(MasterSystem, AlgebraicLoopIsReported) {
  SystemDir d;
  auto p = d.ssd(ssd_system("", ssd_component("g1", "Gain.fmu") + ssd_component("g2", "Gain.fmu"),
                            ssd_connection("g1.y", "g2.u") + ssd_connection("g2.y", "g1.u")));
  auto msg = error_of([&] { load_ssd(p); });
  EXPECT_NE(msg.find("algebraic loop"), std::string::npos) << msg;
  EXPECT_NE(msg.find("g1.y -> g2.u"), std::string::npos) << msg;
  EXPECT_NE(msg.find("g2.y -> g1.u"), std::string::npos) << msg;
}

TEST(MasterSystem, UnknownVariableInAConnection) {
  SystemDir d;
  auto p = d.ssd(ssd_system("", kChain, ssd_connection("gain.yy", "integrator.u")));
  auto msg = error_of([&] { load_ssd(p); });
  EXPECT_NE(msg.find("s.ssd:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("<Connection>"), std::string::npos) << msg;
  EXPECT_NE(msg.find("unknown variable 'yy' in component 'gain'"), std::string::npos) << msg;
  p = d.ssd(ssd_system("", kChain, ssd_connection("gain.y", "nobody.u")));
  EXPECT_NE(error_of([&] { load_ssd(p); }).find("unknown element 'nobody'"), std::string::npos);
  p = d.ssd(ssd_system("", kChain, ssd_connection("gain.u", "integrator.u")));
  EXPECT_NE(error_of([&] { load_ssd(p); }).find("starts at an output"), std::string::npos);
  p = d.ssd(ssd_system("", kChain, ssd_connection("gain.y", "integrator.u") + ssd_connection("integrator.x", "integrator.u")));
  EXPECT_NE(error_of([&] { load_ssd(p); }).find("already fed"), std::string::npos);
}

TEST(MasterSystem, UnitMismatchWithoutTransformationIsAnError) {
  SystemDir d;
  // Integrator input in kelvin: a different dimension than the gain's m/s output.
  edited_fmu("Integrator.fmu", d / "IntegratorK.fmu", [](std::string x) {
    x = replace(x, "<Unit name=\"m/s\"><BaseUnit m=\"1\" s=\"-1\"/></Unit>", "<Unit name=\"K\"><BaseUnit K=\"1\"/></Unit>");
    return replace(x, "<Real unit=\"m/s\" start=\"0\"/>", "<Real unit=\"K\" start=\"0\"/>");
  });
  const std::string comps = ssd_component("gain", "Gain.fmu") + ssd_component("integrator", "IntegratorK.fmu");
  auto p = d.ssd(ssd_system("", comps, ssd_connection("gain.y", "integrator.u")));
  auto msg = error_of([&] { load_ssd(p); });
  EXPECT_NE(msg.find("unit mismatch"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'m/s'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'K'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("s.ssd:"), std::string::npos) << msg;
  // With a LinearTransformation the connection is accepted and carries it.
  p = d.ssd(ssd_system("", comps, ssd_connection("gain.y", "integrator.u", "<ssc:LinearTransformation factor=\"3\" offset=\"273.15\"/>")));
  System sys = load_ssd(p);
  EXPECT_EQ(sys.connections()[0].factor, 3.0);
  EXPECT_EQ(sys.connections()[0].offset, 273.15);
}

TEST(MasterSystem, SameDimensionUnitsAreConverted) {
  SystemDir d;
  // km/h = (1/3.6) m/s: the gain's m/s output must be multiplied by 3.6 (SSP 1.0 unit conversion).
  edited_fmu("Integrator.fmu", d / "IntegratorKmh.fmu", [](std::string x) {
    x = replace(x, "<Unit name=\"m/s\"><BaseUnit m=\"1\" s=\"-1\"/></Unit>",
                "<Unit name=\"km/h\"><BaseUnit m=\"1\" s=\"-1\" factor=\"0.2777777777777778\"/></Unit>");
    return replace(x, "<Real unit=\"m/s\" start=\"0\"/>", "<Real unit=\"km/h\" start=\"0\"/>");
  });
  auto p = d.ssd(ssd_system("", ssd_component("gain", "Gain.fmu") + ssd_component("integrator", "IntegratorKmh.fmu"),
                            ssd_connection("gain.y", "integrator.u")));
  System sys = load_ssd(p);
  EXPECT_NEAR(sys.connections()[0].factor, 3.6, 1e-12);
  EXPECT_EQ(sys.connections()[0].offset, 0.0);
}

TEST(MasterSystem, ParametersFromSsvAndCommandLine) {
  SystemDir d;
  write_file(d / "p.ssv",
             "<?xml version=\"1.0\"?>\n<ssv:ParameterSet version=\"1.0\" name=\"p\" "
             "xmlns:ssv=\"http://ssp-standard.org/SSP1/SystemStructureParameterValues\"><ssv:Parameters>\n"
             "<ssv:Parameter name=\"k\"><ssv:Real value=\"5\"/></ssv:Parameter>\n"
             "<ssv:Parameter name=\"not_there\"><ssv:Real value=\"1\"/></ssv:Parameter>\n"
             "</ssv:Parameters></ssv:ParameterSet>\n");
  const std::string bindings =
      "    <ssd:ParameterBindings><ssd:ParameterBinding source=\"p.ssv\" prefix=\"gain.\"/></ssd:ParameterBindings>\n";
  auto p = d.ssd(ssd_system("", kChain, ssd_connection("gain.y", "integrator.u"), "startTime=\"0\" stopTime=\"1\"", 0.1, bindings));
  System sys = load_ssd(p, {"integrator.x0=7"});
  ASSERT_EQ(sys.parameters().size(), 2u);
  EXPECT_EQ(sys.parameters()[0].value, "5");
  EXPECT_NE(sys.parameters()[0].origin.find("p.ssv:"), std::string::npos);
  EXPECT_EQ(sys.parameters()[1].value, "7");
  ASSERT_FALSE(sys.warnings().empty());
  EXPECT_NE(sys.warnings()[0].find("not_there"), std::string::npos);
  EXPECT_NE(error_of([&] { load_ssd(p, {"integrator.x=1"}); }).find("cannot be set"), std::string::npos);
  EXPECT_NE(error_of([&] { load_ssd(p, {"integrator.x0=abc"}); }).find("not a number"), std::string::npos);
  EXPECT_NE(error_of([&] { load_ssd(p, {"nobody.x0=1"}); }).find("no component named 'nobody'"), std::string::npos);
  EXPECT_NE(error_of([&] { load_ssd(p, {"integrator.x0"}); }).find("component.variable=value"), std::string::npos);
}

TEST(MasterSsp, ErrorsNameFileLineAndElement) {
  SystemDir d;
  auto p = d.ssd("<?xml version=\"1.0\"?>\n<ssd:SystemStructureDescription version=\"1.0\" name=\"x\" "
                 "xmlns:ssd=\"http://ssp-standard.org/SSP1/SystemStructureDescription\">\n"
                 "  <ssd:System name=\"r\">\n    <ssd:Elements>\n"
                 "      <ssd:Component name=\"a\"/>\n"
                 "    </ssd:Elements>\n  </ssd:System>\n</ssd:SystemStructureDescription>\n");
  auto msg = error_of([&] { parse_ssd(p); });
  EXPECT_NE(msg.find("s.ssd:5: <Component>: missing required attribute 'source'"), std::string::npos) << msg;
  p = d.ssd(ssd_system("", ssd_component("a", "Missing.fmu"), ""));
  msg = error_of([&] { load_ssd(p); });
  EXPECT_NE(msg.find("Missing.fmu' not found"), std::string::npos) << msg;
  p = d.ssd("<ssd:SystemStructureDescription version=\"1.0\" name=\"x\"><unclosed>");
  EXPECT_NE(error_of([&] { parse_ssd(p); }).find("malformed XML"), std::string::npos);
  p = d.ssd(ssd_system("", "      <ssd:System name=\"nested\"/>\n", ""));
  EXPECT_NE(error_of([&] { parse_ssd(p); }).find("nested systems are not supported"), std::string::npos);
  p = d.ssd(ssd_system("", kChain, ssd_connection("gain.y", "integrator.u", "<ssc:BooleanMappingTransformation/>")));
  EXPECT_NE(error_of([&] { parse_ssd(p); }).find("only LinearTransformation"), std::string::npos);
}

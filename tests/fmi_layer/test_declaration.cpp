// The declaration API, the GUID derivation and the hidden-state writer/reader, directly.
#include "dieselmpc/fmu/guid.hpp"
#include "dieselmpc/fmu/state_io.hpp"
#include "dieselmpc/fmu/variable.hpp"
#include "dieselmpc/md/from_unit.hpp"
#include "test_support.hpp"

namespace fmi_layer_test {
namespace {

using namespace dieselmpc::fmu;

struct Members {
  double p = 1.0, u = 0.0, y = 0.0;
  std::int32_t n = 3;
  bool b = false;
  std::string s = "x";
};

std::string declaration_error(const std::function<void(Declaration&, Members&)>& body) {
  Members m;
  Declaration d;
  body(d, m);
  try {
    d.finalize();
  } catch (const DeclarationError& e) {
    return e.what();
  }
  return "";
}

TEST(Declaration, LegalCombinationTable) {
  // FMI 2.0 table 2.2.7, spot checks of every causality row.
  EXPECT_TRUE(is_legal_combination(Causality::parameter, Variability::fixed, Initial::exact));
  EXPECT_FALSE(is_legal_combination(Causality::parameter, Variability::fixed, Initial::approx));
  EXPECT_FALSE(is_legal_combination(Causality::parameter, Variability::continuous, Initial::exact));
  EXPECT_TRUE(is_legal_combination(Causality::calculated_parameter, Variability::tunable, Initial::approx));
  EXPECT_FALSE(is_legal_combination(Causality::calculated_parameter, Variability::fixed, Initial::exact));
  EXPECT_TRUE(is_legal_combination(Causality::input, Variability::discrete, Initial::none));
  EXPECT_FALSE(is_legal_combination(Causality::input, Variability::continuous, Initial::exact));
  EXPECT_FALSE(is_legal_combination(Causality::input, Variability::fixed, Initial::none));
  EXPECT_TRUE(is_legal_combination(Causality::output, Variability::constant, Initial::exact));
  EXPECT_FALSE(is_legal_combination(Causality::output, Variability::fixed, Initial::calculated));
  EXPECT_TRUE(is_legal_combination(Causality::output, Variability::continuous, Initial::approx));
  EXPECT_TRUE(is_legal_combination(Causality::local, Variability::tunable, Initial::calculated));
  EXPECT_FALSE(is_legal_combination(Causality::local, Variability::tunable, Initial::exact));
  EXPECT_TRUE(is_legal_combination(Causality::independent, Variability::continuous, Initial::none));
  EXPECT_FALSE(is_legal_combination(Causality::independent, Variability::discrete, Initial::none));
}

TEST(Declaration, RejectsWhatFmiForbids) {
  EXPECT_NE(declaration_error([](Declaration& d, Members& m) {
              d.real("u", m.u).input().initial(Initial::exact);
            }).find("'u': causality=input variability=continuous initial=exact is not a legal"),
            std::string::npos);
  EXPECT_NE(declaration_error([](Declaration& d, Members& m) {
              d.integer("n", m.n).output().variability(Variability::continuous);
            }).find("only Real variables may be continuous"),
            std::string::npos);
  EXPECT_NE(declaration_error([](Declaration& d, Members& m) {
              d.real("a", m.p).parameter();
              d.real("a", m.u).input();
            }).find("'a': declared twice"),
            std::string::npos);
  EXPECT_NE(declaration_error([](Declaration& d, Members& m) {
              d.real("y", m.y).output().depends_on({"nope"});
            }).find("depends on unknown variable 'nope'"),
            std::string::npos);
  EXPECT_NE(declaration_error([](Declaration& d, Members& m) {
              d.real("p", m.p).parameter();
              d.real("y", m.y).output().depends_on({"p"});
            }).find("dependency 'p' must be an input"),
            std::string::npos);
  EXPECT_NE(declaration_error([](Declaration& d, Members& m) {
              d.real("p", m.p).parameter().range(2.0, 3.0);
            }).find("start value outside [min, max]"),
            std::string::npos);
  EXPECT_NE(declaration_error([](Declaration& d, Members& m) {
              d.real("2fast", m.p).parameter();
            }).find("not a legal identifier"),
            std::string::npos);
  EXPECT_NE(declaration_error([](Declaration& d, Members& m) {
              d.boolean("b", m.b).parameter().min(0);
            }).find("min/max are only for Real and Integer"),
            std::string::npos);
  EXPECT_NE(declaration_error([](Declaration& d, Members& m) {
              d.real("p", m.p).parameter().declared_type("Nope");
            }).find("declaredType 'Nope'"),
            std::string::npos);
  EXPECT_EQ(declaration_error([](Declaration& d, Members& m) {
              d.real("p", m.p).parameter().range(0.0, 2.0);
              d.real("u", m.u).input();
              d.real("y", m.y).output().depends_on({"u"}).initial_depends_on({"p", "u"});
              d.integer("n", m.n).parameter();
              d.boolean("b", m.b).input();
              d.string("s", m.s).parameter();
              d.real("engine.cyl[2].T", m.y).local();
            }),
            "");
}

TEST(Declaration, StartValuesComeFromTheMembers) {
  Members m;
  m.p = 4.5;
  m.s = "hello";
  Declaration d;
  d.real("p", m.p).parameter();
  d.string("s", m.s).parameter();
  d.real("y", m.y).output();
  d.finalize();
  EXPECT_TRUE(d.variables()[0].info.has_start);
  EXPECT_EQ(d.variables()[0].info.start_real, 4.5);
  EXPECT_EQ(d.variables()[1].info.start_string, "hello");
  EXPECT_FALSE(d.variables()[2].info.has_start) << "calculated outputs have no start";
  EXPECT_EQ(d.variables()[2].info.value_reference, 2u);
}

TEST(Guid, DependsOnTheWholeInterface) {
  auto guid_with = [](double start, const char* unit, const char* desc) {
    Members m;
    m.p = start;
    Declaration d;
    d.real("p", m.p).parameter().unit(unit).description(desc);
    d.finalize();
    ModelInfo info;
    info.model_name = "M";
    info.model_identifier = "M";
    return interface_guid(info, d);
  };
  const auto g = guid_with(1.0, "kPa", "a");
  EXPECT_EQ(g, guid_with(1.0, "kPa", "a")) << "deterministic";
  EXPECT_NE(g, guid_with(1.0000000000000002, "kPa", "a")) << "start value, to the last bit";
  EXPECT_NE(g, guid_with(1.0, "Pa", "a"));
  EXPECT_NE(g, guid_with(1.0, "kPa", "b"));
  EXPECT_EQ(g.size(), 38u);
  EXPECT_EQ(g.front(), '{');
  EXPECT_EQ(g[9], '-');
}

TEST(Generator, UnknownUnitIsABuildError) {
  Members m;
  Declaration d;
  d.real("p", m.p).parameter().unit("furlong");
  d.finalize();
  ModelInfo info;
  info.model_name = "M";
  info.model_identifier = "M";
  try {
    dieselmpc::md::from_unit(info, d, "2024-01-01T00:00:00Z");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("variable 'p': unit 'furlong' is not in the unit table"),
              std::string::npos)
        << e.what();
  }
}

TEST(StateIo, RoundTripAndTypeChecks) {
  StateWriter w;
  w.write_f64(1.5);
  w.write_i64(-7);
  w.write_bool(true);
  w.write_string("abc");
  const double arr[] = {1, 2, 3};
  w.write_f64_array(arr);
  StateReader r(w.bytes());
  EXPECT_EQ(r.read_f64(), 1.5);
  EXPECT_EQ(r.read_i64(), -7);
  EXPECT_TRUE(r.read_bool());
  EXPECT_EQ(r.read_string(), "abc");
  EXPECT_EQ(r.read_f64_array(), std::vector<double>({1, 2, 3}));
  EXPECT_TRUE(r.at_end());

  StateReader wrong(w.bytes(), "unit X");
  try {
    wrong.read_i64();
    FAIL();
  } catch (const StateFormatError& e) {
    EXPECT_NE(std::string(e.what()).find("unit X: at byte 0 expected a i64 item but found a f64 item"),
              std::string::npos)
        << e.what();
  }
  StateReader past(w.bytes().data(), 3);
  EXPECT_THROW(past.read_f64(), StateFormatError);
  std::vector<std::uint8_t> huge = {5, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x7f};  // string tag
  StateReader hostile(huge.data(), huge.size());
  EXPECT_THROW(hostile.read_string(), StateFormatError) << "a length beyond the data must not allocate";
  double three[3];
  StateReader r2(w.bytes());
  r2.read_f64(); r2.read_i64(); r2.read_bool(); r2.read_string();
  double two[2];
  EXPECT_THROW(r2.read_f64_array_into(two), StateFormatError);
  (void)three;
}

}  // namespace
}  // namespace fmi_layer_test

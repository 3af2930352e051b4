#include "dieselmpc/md/units.hpp"

#include <array>

namespace dieselmpc::md {

namespace {

struct Row {
  std::string_view name;
  int kg, m, s, A, K, mol, cd, rad;
  double factor, offset;
};

constexpr double kPi = 3.14159265358979323846;

// value_SI = factor * value + offset. Stroke, cylinder and cycle counts are dimensionless.
constexpr std::array<Row, 48> kUnits = {{
    //  name           kg  m   s  A  K mol cd rad  factor                 offset
    {"1",              0,  0,  0, 0, 0, 0, 0, 0,  1.0,                   0.0},
    {"%",              0,  0,  0, 0, 0, 0, 0, 0,  0.01,                  0.0},
    {"ppm",            0,  0,  0, 0, 0, 0, 0, 0,  1e-6,                  0.0},
    {"s",              0,  0,  1, 0, 0, 0, 0, 0,  1.0,                   0.0},
    {"ms",             0,  0,  1, 0, 0, 0, 0, 0,  1e-3,                  0.0},
    {"h",              0,  0,  1, 0, 0, 0, 0, 0,  3600.0,                0.0},
    {"1/s",            0,  0, -1, 0, 0, 0, 0, 0,  1.0,                   0.0},
    {"%/s",            0,  0, -1, 0, 0, 0, 0, 0,  0.01,                  0.0},
    {"Hz",             0,  0, -1, 0, 0, 0, 0, 0,  1.0,                   0.0},
    {"m",              0,  1,  0, 0, 0, 0, 0, 0,  1.0,                   0.0},
    {"mm",             0,  1,  0, 0, 0, 0, 0, 0,  1e-3,                  0.0},
    {"m2",             0,  2,  0, 0, 0, 0, 0, 0,  1.0,                   0.0},
    {"m3",             0,  3,  0, 0, 0, 0, 0, 0,  1.0,                   0.0},
    {"mm3",            0,  3,  0, 0, 0, 0, 0, 0,  1e-9,                  0.0},
    {"mm3/stroke",     0,  3,  0, 0, 0, 0, 0, 0,  1e-9,                  0.0},
    {"kg",             1,  0,  0, 0, 0, 0, 0, 0,  1.0,                   0.0},
    {"g",              1,  0,  0, 0, 0, 0, 0, 0,  1e-3,                  0.0},
    {"mg",             1,  0,  0, 0, 0, 0, 0, 0,  1e-6,                  0.0},
    {"mg/stroke",      1,  0,  0, 0, 0, 0, 0, 0,  1e-6,                  0.0},
    {"kg/s",           1,  0, -1, 0, 0, 0, 0, 0,  1.0,                   0.0},
    {"g/s",            1,  0, -1, 0, 0, 0, 0, 0,  1e-3,                  0.0},
    {"kg/h",           1,  0, -1, 0, 0, 0, 0, 0,  1.0 / 3600.0,          0.0},
    {"kg/m3",          1, -3,  0, 0, 0, 0, 0, 0,  1.0,                   0.0},
    {"mg/m3",          1, -3,  0, 0, 0, 0, 0, 0,  1e-6,                  0.0},
    {"Pa",             1, -1, -2, 0, 0, 0, 0, 0,  1.0,                   0.0},
    {"kPa",            1, -1, -2, 0, 0, 0, 0, 0,  1e3,                   0.0},
    {"bar",            1, -1, -2, 0, 0, 0, 0, 0,  1e5,                   0.0},
    {"MPa",            1, -1, -2, 0, 0, 0, 0, 0,  1e6,                   0.0},
    {"K",              0,  0,  0, 0, 1, 0, 0, 0,  1.0,                   0.0},
    {"degC",           0,  0,  0, 0, 1, 0, 0, 0,  1.0,                   273.15},
    {"rad",            0,  0,  0, 0, 0, 0, 0, 1,  1.0,                   0.0},
    {"deg",            0,  0,  0, 0, 0, 0, 0, 1,  kPi / 180.0,           0.0},
    {"rad/s",          0,  0, -1, 0, 0, 0, 0, 1,  1.0,                   0.0},
    {"rpm",            0,  0, -1, 0, 0, 0, 0, 1,  2.0 * kPi / 60.0,      0.0},
    {"N",              1,  1, -2, 0, 0, 0, 0, 0,  1.0,                   0.0},
    {"N.m",            1,  2, -2, 0, 0, 0, 0, 0,  1.0,                   0.0},
    {"J",              1,  2, -2, 0, 0, 0, 0, 0,  1.0,                   0.0},
    {"kJ",             1,  2, -2, 0, 0, 0, 0, 0,  1e3,                   0.0},
    {"W",              1,  2, -3, 0, 0, 0, 0, 0,  1.0,                   0.0},
    {"kW",             1,  2, -3, 0, 0, 0, 0, 0,  1e3,                   0.0},
    {"J/(kg.K)",       0,  2, -2, 0,-1, 0, 0, 0,  1.0,                   0.0},
    {"kg.m2",          1,  2,  0, 0, 0, 0, 0, 0,  1.0,                   0.0},
    // specific fuel consumption: g/kWh = 1e-3 kg / 3.6e6 J
    {"g/kWh",          0, -2,  2, 0, 0, 0, 0, 0,  1e-3 / 3.6e6,          0.0},
    // cost weights (the EMPC's): the reciprocal of what they price
    {"1/kPa2",        -2,  2,  4, 0, 0, 0, 0, 0,  1e-6,                  0.0},
    {"1/%2",           0,  0,  0, 0, 0, 0, 0, 0,  1e4,                   0.0},
    {"1/%",            0,  0,  0, 0, 0, 0, 0, 0,  1e2,                   0.0},
    {"1/ppm",          0,  0,  0, 0, 0, 0, 0, 0,  1e6,                   0.0},
    {"1/mg",          -1,  0,  0, 0, 0, 0, 0, 0,  1e6,                   0.0},
}};

}  // namespace

std::optional<UnitDefinition> known_unit(std::string_view name) {
  for (const auto& r : kUnits) {
    if (r.name != name) continue;
    UnitDefinition u;
    u.name = std::string(r.name);
    BaseUnit b;
    b.kg = r.kg; b.m = r.m; b.s = r.s; b.A = r.A; b.K = r.K; b.mol = r.mol; b.cd = r.cd;
    b.rad = r.rad; b.factor = r.factor; b.offset = r.offset;
    u.base_unit = b;
    return u;
  }
  return std::nullopt;
}

std::vector<std::string_view> known_unit_names() {
  std::vector<std::string_view> out;
  for (const auto& r : kUnits) out.push_back(r.name);
  return out;
}

}  // namespace dieselmpc::md

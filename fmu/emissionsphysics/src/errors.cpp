#include "dieselmpc/emissionsphysics/errors.hpp"
#include "dieselmpc/text/number.hpp"

#include <cmath>
#include <cstdio>

namespace dieselmpc::emissionsphysics::detail {

std::string format_number(double v) { return text::general(v, 9); }

void require_in_range(std::string_view component, std::string_view name, double value, double lo, double hi,
                      std::string_view unit, std::string_view where) {
  if (std::isfinite(value) && value >= lo && value <= hi) return;
  std::string msg(component);
  msg += ": input '";
  msg += name;
  msg += "' = ";
  msg += format_number(value);
  if (!unit.empty()) {
    msg += ' ';
    msg += unit;
  }
  msg += std::isfinite(value) ? " is outside [" : " is not finite (expected [";
  msg += format_number(lo);
  msg += ", ";
  msg += format_number(hi);
  msg += ']';
  if (!std::isfinite(value)) msg += ")";
  if (!where.empty()) {
    msg += " at ";
    msg += where;
  }
  throw InvalidInputError(msg);
}

void require_finite(std::string_view component, std::string_view name, double value, std::string_view where) {
  if (std::isfinite(value)) return;
  std::string msg(component);
  msg += ": input '";
  msg += name;
  msg += "' = ";
  msg += format_number(value);
  msg += " is not finite";
  if (!where.empty()) {
    msg += " at ";
    msg += where;
  }
  throw InvalidInputError(msg);
}

void require_positive_parameter(std::string_view component, std::string_view name, double value,
                                bool allow_zero) {
  if (std::isfinite(value) && (value > 0 || (allow_zero && value == 0))) return;
  std::string msg(component);
  msg += ": parameter '";
  msg += name;
  msg += "' = ";
  msg += format_number(value);
  msg += allow_zero ? " must be finite and >= 0" : " must be finite and > 0";
  throw InvalidParameterError(msg);
}

}  // namespace dieselmpc::emissionsphysics::detail

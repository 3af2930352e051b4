#include "dieselmpc/text/number.hpp"

#include <charconv>
#include <cstdio>
#include <cstdlib>

namespace dieselmpc::text {

std::string shortest(double value) {
  char buf[40];
  const auto result = std::to_chars(buf, buf + sizeof buf, value);
  return std::string(buf, result.ptr);
}

std::string general(double value, int significant_digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", significant_digits, value);
  return buf;
}

std::string shortest_general(double value) {
  char buf[32];
  for (int p = 1; p <= 17; ++p) {
    std::snprintf(buf, sizeof buf, "%.*g", p, value);
    if (std::strtod(buf, nullptr) == value) break;
  }
  return buf;
}

std::string fixed(double value, int decimals) {
  char buf[352];  // DBL_MAX in %f is 309 digits, plus sign, point and up to 40 decimals
  std::snprintf(buf, sizeof buf, "%.*f", decimals, value);
  return buf;
}

}  // namespace dieselmpc::text

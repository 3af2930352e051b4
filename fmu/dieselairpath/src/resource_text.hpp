// Helpers of the plant's resource-file readers (engine parameters, fuel-system maps, smoke-limiter map):
// one message format, "<file>:<line>: <what>", and one whitespace rule. Private to dmpc_airpath_model.
#pragma once

#include <string>

#include "dieselmpc/dieselairpath/errors.hpp"

namespace dieselmpc::airpath::detail {

// Throws ResourceFileError("<source>:<line>: <msg>"); line 0 leaves the line out.
[[noreturn]] inline void fail(const std::string& source, int line, const std::string& msg) {
  throw ResourceFileError(source + (line > 0 ? ":" + std::to_string(line) : std::string()) + ": " + msg);
}

// `s` without leading and trailing blanks, tabs and carriage returns.
inline std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return {};
  return s.substr(b, s.find_last_not_of(" \t\r") - b + 1);
}

}  // namespace dieselmpc::airpath::detail

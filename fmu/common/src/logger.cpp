#include "dieselmpc/fmu/logger.hpp"

namespace dieselmpc::fmu {

namespace {
fmi2Status status_of(LogCategory c) {
  switch (c) {
    case LogCategory::status_warning: return fmi2Warning;
    case LogCategory::status_discard: return fmi2Discard;
    case LogCategory::status_error: return fmi2Error;
    case LogCategory::status_fatal: return fmi2Fatal;
    case LogCategory::status_pending: return fmi2Pending;
    default: return fmi2OK;
  }
}
}  // namespace

bool Logger::enabled(LogCategory c) const {
  if (c == LogCategory::status_error || c == LogCategory::status_fatal) return true;
  return enabled_[static_cast<std::size_t>(c)] ||
         enabled_[static_cast<std::size_t>(LogCategory::all)];
}

void Logger::log(LogCategory category, std::string_view msg) const {
  if (callback_ == nullptr || !enabled(category)) return;
  // FMI 2.0: '#' starts a value-reference escape (#r12#); a literal '#' is written "##".
  std::string text;
  text.reserve(msg.size() + 8);
  for (char ch : msg) {
    text.push_back(ch);
    if (ch == '#') text.push_back('#');
  }
  // The message is a printf format for the importer: pass it as an argument, never as format.
  callback_(env_, instance_name_.c_str(), status_of(category),
            kLogCategoryNames[static_cast<std::size_t>(category)], "%s", text.c_str());
}

bool log_category_from_name(std::string_view name, LogCategory& out) {
  for (std::size_t i = 0; i < kLogCategoryNames.size(); ++i) {
    if (name == kLogCategoryNames[i]) {
      out = static_cast<LogCategory>(i);
      return true;
    }
  }
  return false;
}

}  // namespace dieselmpc::fmu

// The unit's view of the importer's logger: FMI 2.0 log categories, filtered by
// fmi2SetDebugLogging. Never calls a NULL callback.
#pragma once

#include <array>
#include <string>
#include <string_view>

#include "fmi2/fmi2FunctionTypes.h"

namespace dieselmpc::fmu {

// The standard FMI 2.0 categories, in the order they are listed in the model description.
enum class LogCategory { events, status_warning, status_discard, status_error, status_fatal,
                         status_pending, all };
inline constexpr std::array<const char*, 7> kLogCategoryNames = {
    "logEvents", "logStatusWarning", "logStatusDiscard", "logStatusError",
    "logStatusFatal", "logStatusPending", "logAll"};
inline constexpr std::array<const char*, 7> kLogCategoryDescriptions = {
    "Events and lifecycle calls (instantiate, initialization, terminate, reset, state save/restore)",
    "Messages that come with status fmi2Warning (on by default)",
    "Messages that come with status fmi2Discard (on by default)",
    "Messages that come with status fmi2Error (always forwarded)",
    "Messages that come with status fmi2Fatal (always forwarded)",
    "Messages that come with status fmi2Pending (never used: no asynchronous steps)",
    "Everything, including the units' debug messages"};

class Logger {
 public:
  Logger() = default;  // a logger that drops everything (the generator uses it)
  Logger(fmi2CallbackLogger callback, fmi2ComponentEnvironment env, std::string instance_name)
      : callback_(callback), env_(env), instance_name_(std::move(instance_name)) {}

  void event(std::string_view msg) const { log(LogCategory::events, msg); }
  void warning(std::string_view msg) const { log(LogCategory::status_warning, msg); }
  void discard(std::string_view msg) const { log(LogCategory::status_discard, msg); }
  void error(std::string_view msg) const { log(LogCategory::status_error, msg); }
  void fatal(std::string_view msg) const { log(LogCategory::status_fatal, msg); }
  void debug(std::string_view msg) const { log(LogCategory::all, msg); }
  // Error and fatal messages are always forwarded (the importer must learn why a call
  // failed). Warning and discard messages are on by default (they explain a non-OK status)
  // and can be switched off with fmi2SetDebugLogging; events and debug messages are off
  // unless loggingOn was true at fmi2Instantiate or fmi2SetDebugLogging enables them.
  void log(LogCategory category, std::string_view msg) const;

  bool enabled(LogCategory c) const;
  void set_all(bool on) { enabled_.fill(on); }
  void set(LogCategory c, bool on) { enabled_[static_cast<std::size_t>(c)] = on; }
  const std::string& instance_name() const { return instance_name_; }

 private:
  fmi2CallbackLogger callback_ = nullptr;
  fmi2ComponentEnvironment env_ = nullptr;
  std::string instance_name_;
  std::array<bool, 7> enabled_{false, true, true, true, true, true, false};
};

// Category by its FMI name ("logEvents"...), false when unknown.
bool log_category_from_name(std::string_view name, LogCategory& out);

}  // namespace dieselmpc::fmu

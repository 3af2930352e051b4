#include "command_line.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>

namespace dieselmpc::cli {

namespace {

// What CLI11 hands a callback for an option given without a value (its default_str): never a real value.
constexpr const char* kNoValue = "\x1f";

// The name an option's messages use: its first long name, else its first short one.
std::string message_name(const std::string& names) {
  std::string first;
  std::size_t b = 0;
  while (b <= names.size()) {
    const std::size_t e = std::min(names.find(',', b), names.size());
    const std::string n = names.substr(b, e - b);
    if (n.rfind("--", 0) == 0) return n;
    if (first.empty()) first = n;
    b = e + 1;
  }
  return first;
}

}  // namespace

CLI::App* add_command(CLI::App& parent, const std::string& name, const std::string& usage) {
  CLI::App* app = parent.add_subcommand(name);
  app->set_help_flag();
  app->allow_extras();  // unknown options and positionals: refused by the table with the usual messages
  app->add_flag_callback("-h,--help", [usage] { throw HelpRequested{usage}; })->trigger_on_parse();
  return app;
}

CLI::Option* value(CLI::App& app, const std::string& names, std::function<void(const std::string&)> set) {
  const std::string name = message_name(names);
  CLI::Option* o = app.add_option(names, [set, name](const CLI::results_t& results) {
    for (const auto& r : results) {
      if (r == kNoValue) throw UsageError(name + " needs a value");
      set(r);
    }
    return true;
  });
  o->expected(0, 1)->default_str(kNoValue)->trigger_on_parse()->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  return o;
}

CLI::Option* flag(CLI::App& app, const std::string& names, std::function<void()> set) {
  CLI::Option* o = app.add_flag_callback(names, std::move(set));
  o->trigger_on_parse()->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  return o;
}

CLI::Option* text(CLI::App& app, const std::string& names, std::string& field) {
  return value(app, names, [&field](const std::string& s) { field = s; });
}
CLI::Option* path(CLI::App& app, const std::string& names, std::filesystem::path& field) {
  return value(app, names, [&field](const std::string& s) { field = s; });
}
CLI::Option* texts(CLI::App& app, const std::string& names, std::vector<std::string>& field) {
  return value(app, names, [&field](const std::string& s) { field.push_back(s); });
}
CLI::Option* number(CLI::App& app, const std::string& names, double& field) {
  const std::string name = message_name(names);
  return value(app, names, [&field, name](const std::string& s) { field = finite_number(name, s); });
}
CLI::Option* count(CLI::App& app, const std::string& names, unsigned long long& field) {
  const std::string name = message_name(names);
  return value(app, names, [&field, name](const std::string& s) { field = non_negative_integer(name, s); });
}
CLI::Option* set_true(CLI::App& app, const std::string& names, bool& field) {
  return flag(app, names, [&field] { field = true; });
}
CLI::Option* set_false(CLI::App& app, const std::string& names, bool& field) {
  return flag(app, names, [&field] { field = false; });
}

double finite_number(const std::string& option, const std::string& s) {
  char* end = nullptr;
  errno = 0;
  const double value = std::strtod(s.c_str(), &end);
  if (s.empty() || *end != '\0' || errno == ERANGE || !std::isfinite(value))
    throw UsageError(option + " " + s + ": not a finite number");
  return value;
}

unsigned long long non_negative_integer(const std::string& option, const std::string& s) {
  char* end = nullptr;
  errno = 0;
  const unsigned long long value = std::strtoull(s.c_str(), &end, 10);
  if (s.empty() || *end != '\0' || errno == ERANGE || s[0] == '-')
    throw UsageError(option + " " + s + ": not a non-negative integer");
  return value;
}

std::string joined_command(const std::vector<std::string>& args) {
  std::string s = "dieselmpc";
  for (const auto& a : args) s += " " + a;
  return s;
}

}  // namespace dieselmpc::cli

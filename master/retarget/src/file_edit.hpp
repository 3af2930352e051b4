// Private to master/retarget: reading, writing and editing the shipped text files retarget copies into DIR.
#pragma once

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

namespace dieselmpc::retarget::detail {

// A failed step or file operation of retarget (reported with the step that failed).
class StepError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

inline std::string read_text(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw StepError("cannot read " + file.string());
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

inline void write_text(const std::filesystem::path& file, const std::string& text) {
  std::filesystem::create_directories(file.parent_path());
  std::ofstream out(file, std::ios::trunc);
  out << text;
  if (!out) throw StepError("cannot write " + file.string());
}

// The shipped files are edited at named places; a place that moved is an error naming the file.
inline void replace_once(std::string& text, const std::string& from, const std::string& to,
                         const std::filesystem::path& file) {
  const auto at = text.find(from);
  if (at == std::string::npos)
    throw StepError(file.string() + ": expected text not found (the shipped file changed?): " + from);
  text.replace(at, from.size(), to);
}

inline std::string num(double x, const char* format = "%.6g") {
  char b[64];
  std::snprintf(b, sizeof b, format, x);
  return b;
}

}  // namespace dieselmpc::retarget::detail

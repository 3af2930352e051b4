// dieselmpc check (check/command.hpp).
#include "dieselmpc/check/command.hpp"

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

#include "dieselmpc/common/usage_error.hpp"

namespace dieselmpc::check {

namespace {
namespace fs = std::filesystem;
// Where the FMI 2.0 schema is, when --schema-dir is not given; `looked` collects the places tried.
fs::path find_fmi2_schema_dir(std::vector<std::string>& looked) {
  auto has_schema = [&](const fs::path& dir) {
    looked.push_back(dir.string());
    std::error_code ec;
    return fs::is_regular_file(dir / "fmi2ModelDescription.xsd", ec);
  };
  if (const char* env = std::getenv("DIESELMPC_FMI2_SCHEMA_DIR"); env && *env) {
    if (has_schema(env)) return env;
  }
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec)
    for (fs::path dir = exe.parent_path(); !dir.empty(); dir = dir.parent_path()) {
      if (has_schema(dir / "schemas" / "fmi2-schema")) return dir / "schemas" / "fmi2-schema";
      if (dir == dir.root_path() || looked.size() > 6) break;
    }
  if (has_schema(fs::path("..") / "shared" / "fmi2-schema")) return fs::path("..") / "shared" / "fmi2-schema";
  return {};
}
}  // namespace

int run(const CheckCommandOptions& options) {
  CheckOptions o = options.check;
  const bool schema_given = options.schema_given, quiet = options.quiet;
  const std::vector<std::string>& files = options.files;
  if (files.empty()) throw UsageError("missing the FMU to check");
  if (!schema_given) {
    std::vector<std::string> looked;
    o.schema_dir = find_fmi2_schema_dir(looked);
    if (o.schema_dir.empty()) {
      o.schema_searched = "no FMI 2.0 schema found (looked in";
      for (const auto& l : looked) o.schema_searched += " " + l;
      o.schema_searched += "); give --schema-dir DIR or set DIESELMPC_FMI2_SCHEMA_DIR to the official fmi2-schema folder";
    }
  }
  int failed = 0;
  for (const auto& f : files) {
    CheckReport r = check_fmu(f, o);
    if (!quiet)
      for (const auto& n : r.notes) std::printf("  ok   %s\n", n.c_str());
    for (const auto& w : r.warnings) std::printf("  warn %s\n", w.c_str());
    for (const auto& e : r.errors) std::printf("  FAIL %s\n", e.c_str());
    std::printf("%s: %s (%zu error%s, %zu warning%s)\n", f.c_str(), r.ok() ? "passed" : "FAILED", r.errors.size(),
                r.errors.size() == 1 ? "" : "s", r.warnings.size(), r.warnings.size() == 1 ? "" : "s");
    failed += !r.ok();
  }
  std::fflush(stdout);
  return failed ? 1 : 0;
}

}  // namespace dieselmpc::check

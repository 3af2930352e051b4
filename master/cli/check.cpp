// dieselmpc check: schema, FMI 2.0 rules, exported symbols, short run; non-zero exit on any problem.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

#include "cli/check_fmu.hpp"
#include "cli/subcommands.hpp"


namespace dieselmpc::cli {

namespace {
const char* kUsage = R"(usage: dieselmpc check MODEL.fmu [MODEL2.fmu ...] [options]

Checks what a strict importer checks, and names each problem (file:line where it applies):
  1. the archive (unsafe entries: absolute or '..' paths, symlinks, duplicates, oversize),
  2. modelDescription.xml against the official FMI 2.0 XML schema (a warning says so when none is found),
  3. the FMI 2.0 rules: causality/variability/initial combinations, start values, unique names,
     units defined, ModelStructure Outputs/Derivatives/InitialUnknowns complete and ordered,
  4. binaries/linux64/<modelIdentifier>.so: the 34 Co-Simulation functions, other exports,
     fmi2GetVersion/fmi2GetTypesPlatform,
  5. a short run in a child process: wrong GUID refused, instantiate, initialize, steps (outputs
     finite), FMU state save/restore and serialization when declared, reset, terminate.
Exit status: 0 when there is no error (warnings allowed), 1 otherwise.

  --schema-dir DIR   FMI 2.0 schema folder (fmi2ModelDescription.xsd and the files it includes); default:
                     $DIESELMPC_FMI2_SCHEMA_DIR, else schemas/fmi2-schema beside or above this binary
                     (the build copies it there from ../shared), else ../shared/fmi2-schema
  --no-run           skip the short run
  --stop T, --step H the short run's interval end and step (default: DefaultExperiment, 10 steps)
  --timeout S        kill the short run after S seconds (default 60)
  --max-entry-bytes N  refuse archive entries inflating beyond N bytes (default 1 GiB; total 4 GiB)
  --replay-ignore A,B  outputs that measure the host (wall-clock solve times): not compared when a run
                     is replayed from a restored FMU state
  --quiet            print only problems
)";
}  // namespace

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

int check_main(int argc, char** argv) {
  Args a(argc, argv, "check");
  CheckOptions o;
  bool schema_given = false;
  std::vector<std::string> files;
  bool quiet = false;
  while (!a.done()) {
    std::string s;
    double d;
    unsigned long long n;
    std::string list;
    if (a.flag("--help") || a.flag("-h")) {
      std::fputs(kUsage, stdout);
      return 0;
    }
    if (a.option("--schema-dir", s)) {
      o.schema_dir = s;
      schema_given = true;
    }
    else if (a.flag("--no-run")) o.run = false;
    else if (a.option("--stop", d)) o.stop = d;
    else if (a.option("--step", d)) o.step = d;
    else if (a.option("--timeout", n)) o.timeout_seconds = static_cast<int>(n);
    else if (a.option("--max-entry-bytes", n)) o.limits.max_entry_bytes = n;
    else if (a.option("--replay-ignore", list)) {
      for (std::size_t b = 0; b <= list.size();) {
        const std::size_t e = std::min(list.find(',', b), list.size());
        if (e > b) o.replay_ignore.push_back(list.substr(b, e - b));
        b = e + 1;
      }
    }
    else if (a.flag("--quiet") || a.flag("-q")) quiet = true;
    else files.push_back(a.positional());
  }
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

}  // namespace dieselmpc::cli

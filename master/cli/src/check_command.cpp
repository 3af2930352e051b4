// `dieselmpc check` on the command table: master/check/include/dieselmpc/check/command.hpp.
#include "dieselmpc/check/command.hpp"
#include "command_line.hpp"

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

Command check_command(CLI::App& root) {
  auto o = std::make_shared<check::CheckCommandOptions>();
  check::CheckOptions& c = o->check;
  CLI::App* app = add_command(root, "check", kUsage);
  value(*app, "--schema-dir", [o](const std::string& s) {
    o->check.schema_dir = s;
    o->schema_given = true;
  });
  set_false(*app, "--no-run", c.run);
  value(*app, "--stop", [&c](const std::string& s) { c.stop = finite_number("--stop", s); });
  value(*app, "--step", [&c](const std::string& s) { c.step = finite_number("--step", s); });
  value(*app, "--timeout", [&c](const std::string& s) { c.timeout_seconds = static_cast<int>(non_negative_integer("--timeout", s)); });
  value(*app, "--max-entry-bytes", [&c](const std::string& s) { c.limits.max_entry_bytes = non_negative_integer("--max-entry-bytes", s); });
  value(*app, "--replay-ignore", [&c](const std::string& list) {
    for (std::size_t b = 0; b <= list.size();) {
      const std::size_t e = std::min(list.find(',', b), list.size());
      if (e > b) c.replay_ignore.push_back(list.substr(b, e - b));
      b = e + 1;
    }
  });
  set_true(*app, "-q,--quiet", o->quiet);
  return {app, kUsage, [o](const std::string& f) { o->files.push_back(f); }, [o] { return check::run(*o); }};
}

}  // namespace dieselmpc::cli

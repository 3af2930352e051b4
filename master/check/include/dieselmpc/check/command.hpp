// `dieselmpc check`: schema, FMI 2.0 rules, exported symbols and a short run of each FMU (check_fmu.hpp),
// one report per FMU on stdout.
#pragma once

#include <string>
#include <vector>

#include "dieselmpc/check/check_fmu.hpp"

namespace dieselmpc::check {

struct CheckCommandOptions {
  CheckOptions check;                // its schema_dir is searched for when schema_given is false
  bool schema_given = false;         // --schema-dir
  std::vector<std::string> files;    // the FMUs
  bool quiet = false;                // print only problems
};

// Exit status 0 when no FMU has an error (warnings allowed), 1 otherwise; no FMU is a UsageError.
int run(const CheckCommandOptions& options);

}  // namespace dieselmpc::check

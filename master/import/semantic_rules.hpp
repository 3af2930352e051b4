// The FMI 2.0 rules a strict importer checks on a parsed model description beyond the XML schema
// (FMI 2.0.x standard, sections 2.2.3-2.2.8). Kept as a function of a ModelDescription alone so it
// can later be reconciled with the export layer's own checker (fmu/common, modelDescription/).
#pragma once

#include <string>
#include <vector>

#include "import/model_description.hpp"

namespace dieselmpc::master {

struct Problem {
  enum class Severity { Warning, Error } severity = Severity::Error;
  int line = 0;           // line in modelDescription.xml; 0 = not tied to one element
  std::string rule;       // short rule id, e.g. "causality-variability"
  std::string message;    // what is wrong, naming the variable
};

std::vector<Problem> check_semantics(const ModelDescription& md);

// "file:line: error [rule]: message"
std::string format_problem(const std::string& file, const Problem& p);

}  // namespace dieselmpc::master

// The master's view of modelDescription.xml is the project's one representation and parser
// (modelDescription/: dieselmpc::md, targets dieselmpc_md / dieselmpc_md_xml). This header only
// brings those names into dieselmpc::master and turns parse errors into ImportError.
#pragma once

#include <filesystem>
#include <string>

#include "dieselmpc/md/model_description.hpp"
#include "dieselmpc/import/archive.hpp"

namespace dieselmpc::master {

using md::BaseUnit;
using md::CoSimulation;
using md::DefaultExperiment;
using md::DisplayUnit;
using md::ModelDescription;
using md::ScalarVariable;
using md::SimpleType;
using md::Unknown;
using md::VarType;
using md::default_initial;
using md::to_string;
using Unit = md::UnitDefinition;
using CoSimulationCaps = md::CoSimulation;

// md::parse_model_description_file / _string, with md::ParseError rethrown as ImportError (same
// text: "<file>:<line>: ..."), so that callers of the import layer catch one exception type.
ModelDescription parse_model_description(const std::filesystem::path& file);
ModelDescription parse_model_description_text(const std::string& xml, const std::string& source);

}  // namespace dieselmpc::master

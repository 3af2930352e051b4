// The SSP 1.0 subset the master reads: a flat SystemStructureDescription (.ssd) and parameter-value
// files (.ssv). What is read is documented in docs/master.md; anything outside the subset that would
// change the meaning of the system (nested systems, parameter mappings, signal dictionaries,
// non-FMU components) is refused with file, line and element rather than silently ignored.
#pragma once

#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "dieselmpc/import/model_description.hpp"

namespace dieselmpc::master {

class SystemError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

struct SspConnector {
  std::string name;
  std::string kind;  // input, output, parameter, calculatedParameter, inout
  std::optional<VarType> type;
  std::string unit;
  int line = 0;
};

struct ParameterValue {
  std::string name;   // as bound: "var" (component binding) or "comp.var" (system binding)
  VarType type = VarType::Real;
  std::string value;  // text, as written (a String "file:REL" resolved to the absolute path, REL relative to the .ssv)
  std::string unit;
  std::string origin;  // "file.ssv:12"
};

struct SspComponent {
  std::string name;
  std::filesystem::path source;  // resolved against the .ssd folder
  std::string source_text;       // as written
  std::vector<SspConnector> connectors;
  std::vector<ParameterValue> parameters;  // from the component's own bindings, in precedence order
  int line = 0;
};

struct SspConnection {
  std::string start_element, start_connector;  // start_element "" = a system connector
  std::string end_element, end_connector;
  std::optional<double> factor, offset;        // LinearTransformation
  bool suppress_unit_conversion = false;
  int line = 0;
  std::string start_name() const { return start_element.empty() ? start_connector : start_element + "." + start_connector; }
  std::string end_name() const { return end_element.empty() ? end_connector : end_element + "." + end_connector; }
};

struct SystemSpec {
  std::filesystem::path file;
  std::filesystem::path archive;            // the .ssp it came from ("" for an .ssd)
  std::shared_ptr<const TempDir> unpacked;  // the .ssp's extracted folder, kept while the spec lives
  std::string name, system_name;
  std::vector<SspConnector> connectors;  // system-level
  std::vector<SspComponent> components;
  std::vector<SspConnection> connections;
  std::vector<ParameterValue> parameters;  // from system-level bindings ("comp.var"), in precedence order
  std::map<std::string, Unit> units;       // ssd Units
  std::optional<double> start_time, stop_time;
  // From the DefaultExperiment annotation type="org.dieselmpc.experiment": <Experiment stepSize=".."/>.
  std::optional<double> step_size;
  std::vector<std::string> warnings;  // things ignored (e.g. geometry is fine; unknown annotations)
};

// Parses an .ssd file, or an .ssp archive (its SystemStructure.ssd). Throws SystemError "file:line:
// <Element>: message" (an unsafe or broken archive: ImportError naming the entry).
SystemSpec parse_ssd(const std::filesystem::path& file);
// Parses an .ssv file; names are prefixed with `prefix` (the binding's prefix attribute).
std::vector<ParameterValue> parse_ssv(const std::filesystem::path& file, const std::string& prefix = "");

}  // namespace dieselmpc::master

// Build tool: packs a system file and its FMUs into a self-contained SSP 1.0 archive folder (zipped by the
// build, cmake/ or resources/systems/CMakeLists.txt):
//   OUT/SystemStructure.ssd       the system, with a Connectors list on every component (every input and
//                                 output of its FMU, with unit), FMU sources and parameter bindings inside
//                                 the archive, the standard DefaultExperiment (plus the step annotation)
//   OUT/resources/<X>.fmu         the FMUs (copied from FMU_DIR, looked up by the .ssd's source name)
//   OUT/resources/<comp>_start.ssv   start values of the component's inputs (its FMU's own start values):
//                                 a tool that starts connectors from bound values stays in the declared ranges
//   OUT/resources/<comp>.ssv      the component's bound parameter values of the source .ssd (e.g. the tuning)
// usage: dmpc_ssp_pack SYSTEM.ssd FMU_DIR OUT_DIR
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>

#include "dieselmpc/system/ssp.hpp"
#include "dieselmpc/text/number.hpp"

namespace fs = std::filesystem;
using namespace dieselmpc::master;

namespace {

std::string xml_escape(const std::string& s) {
  std::string r;
  for (char c : s) {
    switch (c) {
      case '&': r += "&amp;"; break;
      case '<': r += "&lt;"; break;
      case '>': r += "&gt;"; break;
      case '"': r += "&quot;"; break;
      default: r += c;
    }
  }
  return r;
}

const char* type_element(VarType t) {
  switch (t) {
    case VarType::Real: return "Real";
    case VarType::Integer: return "Integer";
    case VarType::Boolean: return "Boolean";
    case VarType::String: return "String";
    default: return "Real";
  }
}

std::string base_unit(const BaseUnit& b) {
  std::ostringstream os;
  os << "<ssc:BaseUnit";
  const std::pair<const char*, int> exps[] = {{"kg", b.kg}, {"m", b.m}, {"s", b.s}, {"A", b.A}, {"K", b.K},
                                              {"mol", b.mol}, {"cd", b.cd}, {"rad", b.rad}};
  for (const auto& [n, e] : exps)
    if (e != 0) os << ' ' << n << "=\"" << e << '"';
  if (b.factor != 1.0) os << " factor=\"" << dieselmpc::text::shortest_general(b.factor) << '"';
  if (b.offset != 0.0) os << " offset=\"" << dieselmpc::text::shortest_general(b.offset) << '"';
  os << "/>";
  return os.str();
}

void write_ssv(const fs::path& file, const std::string& set_name, const std::string& comment,
               const std::vector<ParameterValue>& values, const ModelDescription& md) {
  std::ofstream os(file);
  os << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<!-- " << xml_escape(comment) << " -->\n"
     << "<ssv:ParameterSet version=\"1.0\" name=\"" << xml_escape(set_name) << "\"\n"
     << "    xmlns:ssv=\"http://ssp-standard.org/SSP1/SystemStructureParameterValues\"\n"
     << "    xmlns:ssc=\"http://ssp-standard.org/SSP1/SystemStructureCommon\">\n  <ssv:Parameters>\n";
  std::set<std::string> units;
  for (const auto& v : values) {
    os << "    <ssv:Parameter name=\"" << xml_escape(v.name) << "\"><ssv:" << type_element(v.type) << " value=\""
       << xml_escape(v.value) << '"';
    if (!v.unit.empty() && v.type == VarType::Real) {
      os << " unit=\"" << xml_escape(v.unit) << '"';
      units.insert(v.unit);
    }
    os << "/></ssv:Parameter>\n";
  }
  os << "  </ssv:Parameters>\n";
  if (!units.empty()) {
    os << "  <ssv:Units>\n";
    for (const auto& u : units) {
      const Unit* def = md.find_unit(u);
      if (!def || !def->base_unit) throw std::runtime_error(file.string() + ": unit '" + u + "' is not defined by the FMU");
      os << "    <ssc:Unit name=\"" << xml_escape(u) << "\">" << base_unit(*def->base_unit) << "</ssc:Unit>\n";
    }
    os << "  </ssv:Units>\n";
  }
  os << "</ssv:ParameterSet>\n";
  if (!os) throw std::runtime_error("cannot write " + file.string());
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: dmpc_ssp_pack SYSTEM.ssd FMU_DIR OUT_DIR\n");
    return 2;
  }
  try {
    const fs::path ssd = argv[1], fmu_dir = argv[2], out = argv[3];
    const SystemSpec spec = parse_ssd(ssd);
    fs::remove_all(out);
    fs::create_directories(out / "resources");
    std::map<std::string, Unit> units = spec.units;  // every unit a connector uses, from the FMUs
    std::ostringstream elements;
    for (const auto& c : spec.components) {
      const fs::path fmu_file = fmu_dir / fs::path(c.source_text).filename();
      const fs::path unpacked = fmu_dir / fmu_file.stem();  // the build's unpacked copy beside the archive
      const ModelDescription md = parse_model_description(unpacked / "modelDescription.xml");
      fs::copy_file(fmu_file, out / "resources" / fmu_file.filename(), fs::copy_options::overwrite_existing);
      elements << "      <ssd:Component name=\"" << xml_escape(c.name) << "\" source=\"resources/"
               << xml_escape(fmu_file.filename().string()) << "\" type=\"application/x-fmu-sharedlibrary\">\n"
               << "        <ssd:Connectors>\n";
      std::vector<ParameterValue> starts;
      for (const auto& v : md.variables) {
        if (v.causality != "input" && v.causality != "output") continue;
        elements << "          <ssd:Connector name=\"" << xml_escape(v.name) << "\" kind=\"" << v.causality << "\"><ssc:"
                 << type_element(v.type);
        if (v.type == VarType::Real && !v.unit.empty()) {
          elements << " unit=\"" << xml_escape(v.unit) << '"';
          if (const Unit* u = md.find_unit(v.unit)) units.emplace(v.unit, *u);
        }
        elements << "/></ssd:Connector>\n";
        if (v.causality == "input" && v.start) starts.push_back({v.name, v.type, *v.start, "", ""});
      }
      elements << "        </ssd:Connectors>\n        <ssd:ParameterBindings>\n";
      const std::string start_file = c.name + "_start.ssv";
      write_ssv(out / "resources" / start_file, c.name + "_start",
                "Start values of " + c.name + "'s inputs (" + md.model_name +
                    "'s own, in its units): a tool that starts its connectors from bound values stays in range",
                starts, md);
      elements << "          <ssd:ParameterBinding source=\"resources/" << start_file << "\"/>\n";
      if (!c.parameters.empty()) {
        const std::string file = c.name + ".ssv";
        write_ssv(out / "resources" / file, c.name,
                  "Parameter values of component " + c.name + " as bound in " + ssd.filename().string() + " (" +
                      c.parameters.front().origin + " ...)",
                  c.parameters, md);
        elements << "          <ssd:ParameterBinding source=\"resources/" << file << "\"/>\n";
      }
      elements << "        </ssd:ParameterBindings>\n      </ssd:Component>\n";
    }
    std::ofstream os(out / "SystemStructure.ssd");
    os << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
       << "<!-- " << xml_escape(spec.name) << " packed from " << xml_escape(ssd.filename().string())
       << " by dmpc_ssp_pack (the build): a self-contained SSP 1.0 archive, docs/importing.md -->\n"
       << "<ssd:SystemStructureDescription version=\"1.0\" name=\"" << xml_escape(spec.name) << "\"\n"
       << "    xmlns:ssd=\"http://ssp-standard.org/SSP1/SystemStructureDescription\"\n"
       << "    xmlns:ssc=\"http://ssp-standard.org/SSP1/SystemStructureCommon\">\n"
       << "  <ssd:System name=\"" << xml_escape(spec.system_name) << "\">\n";
    if (!spec.connectors.empty()) {
      os << "    <ssd:Connectors>\n";
      for (const auto& k : spec.connectors) {
        os << "      <ssd:Connector name=\"" << xml_escape(k.name) << "\" kind=\"" << k.kind << "\"><ssc:"
           << type_element(k.type.value_or(VarType::Real));
        if (!k.unit.empty()) os << " unit=\"" << xml_escape(k.unit) << '"';
        os << "/></ssd:Connector>\n";
      }
      os << "    </ssd:Connectors>\n";
    }
    os << "    <ssd:Elements>\n" << elements.str() << "    </ssd:Elements>\n    <ssd:Connections>\n";
    for (const auto& c : spec.connections) {
      os << "      <ssd:Connection";
      if (!c.start_element.empty()) os << " startElement=\"" << xml_escape(c.start_element) << '"';
      os << " startConnector=\"" << xml_escape(c.start_connector) << '"';
      if (!c.end_element.empty()) os << " endElement=\"" << xml_escape(c.end_element) << '"';
      os << " endConnector=\"" << xml_escape(c.end_connector) << '"';
      if (c.suppress_unit_conversion) os << " suppressUnitConversion=\"true\"";
      if (c.factor || c.offset) {
        os << "><ssc:LinearTransformation";
        if (c.factor) os << " factor=\"" << dieselmpc::text::shortest_general(*c.factor) << '"';
        if (c.offset) os << " offset=\"" << dieselmpc::text::shortest_general(*c.offset) << '"';
        os << "/></ssd:Connection>\n";
      } else {
        os << "/>\n";
      }
    }
    os << "    </ssd:Connections>\n";
    if (spec.step_size) {
      // SSP allows tool annotations. OMSimulator takes the system kind (co-simulation, fixed step) from
      // its own, as its exported .ssd files write it; written from those files, not tested with the tool.
      os << "    <ssd:Annotations>\n      <ssc:Annotation type=\"org.openmodelica\">\n"
         << "        <oms:Annotations xmlns:oms=\"https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd\">\n"
         << "          <oms:SimulationInformation>\n            <oms:FixedStepMaster description=\"oms-ma\" stepSize=\""
         << dieselmpc::text::shortest_general(*spec.step_size) << "\"/>\n          </oms:SimulationInformation>\n        </oms:Annotations>\n"
         << "      </ssc:Annotation>\n    </ssd:Annotations>\n";
    }
    os << "  </ssd:System>\n  <ssd:Units>\n";
    for (const auto& [name, u] : units)
      if (u.base_unit) os << "    <ssc:Unit name=\"" << xml_escape(name) << "\">" << base_unit(*u.base_unit) << "</ssc:Unit>\n";
    os << "  </ssd:Units>\n  <ssd:DefaultExperiment";
    if (spec.start_time) os << " startTime=\"" << dieselmpc::text::shortest_general(*spec.start_time) << '"';
    if (spec.stop_time) os << " stopTime=\"" << dieselmpc::text::shortest_general(*spec.stop_time) << '"';
    if (spec.step_size) {
      // SSP 1.0 has no step size; tools read it from their own annotation (this one is ours).
      os << ">\n    <ssd:Annotations>\n      <ssc:Annotation type=\"org.dieselmpc.experiment\">\n"
         << "        <dmpc:Experiment xmlns:dmpc=\"urn:dieselmpc:experiment\" stepSize=\"" << dieselmpc::text::shortest_general(*spec.step_size)
         << "\"/>\n      </ssc:Annotation>\n    </ssd:Annotations>\n  </ssd:DefaultExperiment>\n";
    } else {
      os << "/>\n";
    }
    os << "</ssd:SystemStructureDescription>\n";
    if (!os) throw std::runtime_error("cannot write " + (out / "SystemStructure.ssd").string());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dmpc_ssp_pack: %s\n", e.what());
    return 1;
  }
  return 0;
}

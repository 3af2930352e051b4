// Builds .ssd text for tests (valid against the SSP 1.0 schema).
#pragma once

#include <string>

namespace dmpc_test {

inline std::string ssd_component(const std::string& name, const std::string& source, const std::string& inner = "") {
  return "      <ssd:Component name=\"" + name + "\" source=\"" + source + "\">" + inner + "</ssd:Component>\n";
}

inline std::string ssd_connection(const std::string& from, const std::string& to, const std::string& inner = "") {
  auto part = [](const std::string& s, const char* el, const char* con) {
    auto dot = s.find('.');
    if (dot == std::string::npos) return std::string(con) + "=\"" + s + "\"";
    return std::string(el) + "=\"" + s.substr(0, dot) + "\" " + con + "=\"" + s.substr(dot + 1) + "\"";
  };
  return "      <ssd:Connection " + part(from, "startElement", "startConnector") + " " +
         part(to, "endElement", "endConnector") + (inner.empty() ? "/>\n" : ">" + inner + "</ssd:Connection>\n");
}

// connectors: <ssd:Connector .../> lines for the system; experiment: start/stop (step in the annotation).
inline std::string ssd_system(const std::string& connectors, const std::string& elements, const std::string& connections,
                              const std::string& experiment = "startTime=\"0\" stopTime=\"1\"", double step = 0.1,
                              const std::string& system_extra = "") {
  return "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
         "<ssd:SystemStructureDescription version=\"1.0\" name=\"test\"\n"
         "    xmlns:ssd=\"http://ssp-standard.org/SSP1/SystemStructureDescription\"\n"
         "    xmlns:ssc=\"http://ssp-standard.org/SSP1/SystemStructureCommon\">\n"
         "  <ssd:System name=\"root\">\n" +
         (connectors.empty() ? "" : "    <ssd:Connectors>\n" + connectors + "    </ssd:Connectors>\n") + system_extra +
         "    <ssd:Elements>\n" + elements + "    </ssd:Elements>\n" +
         (connections.empty() ? "" : "    <ssd:Connections>\n" + connections + "    </ssd:Connections>\n") +
         "  </ssd:System>\n"
         "  <ssd:DefaultExperiment " + experiment + ">\n"
         "    <ssd:Annotations><ssc:Annotation type=\"org.dieselmpc.experiment\">"
         "<dmpc:Experiment xmlns:dmpc=\"urn:dieselmpc:experiment\" stepSize=\"" + std::to_string(step) + "\"/>"
         "</ssc:Annotation></ssd:Annotations>\n"
         "  </ssd:DefaultExperiment>\n"
         "</ssd:SystemStructureDescription>\n";
}

inline std::string ssd_input(const std::string& name, const std::string& unit = "") {
  return "      <ssd:Connector name=\"" + name + "\" kind=\"input\"><ssc:Real" + (unit.empty() ? "" : " unit=\"" + unit + "\"") + "/></ssd:Connector>\n";
}
inline std::string ssd_output(const std::string& name) {
  return "      <ssd:Connector name=\"" + name + "\" kind=\"output\"><ssc:Real/></ssd:Connector>\n";
}

}  // namespace dmpc_test

// XML Schema validation with libxml2 (used by `check` for modelDescription.xml against the FMI 2.0
// schema, and by the tests for .ssd/.ssv files against the SSP 1.0 schema).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace dieselmpc::master {

// Validates `xml` against the schema `xsd` (its includes/imports resolve relative to it, locally).
// Returns one "file:line: message" per violation; empty = valid. Throws ImportError when the
// schema itself cannot be read or the document is not well-formed.
std::vector<std::string> validate_xml(const std::filesystem::path& xml, const std::filesystem::path& xsd);

}  // namespace dieselmpc::master

// Reading modelDescription.xml (libxml2) and validating it against an XSD. Hardened for
// third-party FMUs: no network (XML_PARSE_NONET), no entity substitution, no DTD loading, and a
// document with a DOCTYPE is refused. Linked by tests and by the master; never by an FMU binary.
#pragma once

#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "dieselmpc/md/model_description.hpp"

namespace dieselmpc::md {

class ParseError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Throws ParseError "<file>:<line>: <what> (in <Element>)" on malformed XML, a DOCTYPE, a root
// other than fmiModelDescription, fmiVersion other than 2.0, missing identifiers (modelIdentifier,
// variable name and valueReference, Unknown index), unknown type elements or unreadable attribute
// values. All other FMI rules are left to check_semantics().
ModelDescription parse_model_description_file(const std::filesystem::path& file);
ModelDescription parse_model_description_string(const std::string& xml,
                                                const std::string& name_for_errors);

// Validates against an XSD (e.g. shared/fmi2-schema/fmi2ModelDescription.xsd, or the SSP 1.0
// schemas; includes/imports resolve relative to it, locally). Returns the schema violations as
// "<file>:<line>: <message>" (empty = valid). Throws ParseError when the schema cannot be loaded
// or the document is not well-formed.
std::vector<std::string> validate_against_schema(const std::filesystem::path& xml_file,
                                                 const std::filesystem::path& xsd_file);

}  // namespace dieselmpc::md

// Reading modelDescription.xml (libxml2) and validating it against the official FMI 2.0 XSD.
// Linked by tests and by the master; never by an FMU binary.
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

// Throws ParseError "<file>:<line>: <what>" on malformed XML or malformed attribute values.
ModelDescription parse_model_description_file(const std::filesystem::path& file);
ModelDescription parse_model_description_string(const std::string& xml,
                                                const std::string& name_for_errors);

// Validates against an XSD (e.g. shared/fmi2-schema/fmi2ModelDescription.xsd). Returns the
// schema violations as "<file>:<line>: <message>" (empty = valid). Throws ParseError when the
// schema itself cannot be loaded.
std::vector<std::string> validate_against_schema(const std::filesystem::path& xml_file,
                                                 const std::filesystem::path& xsd_file);

}  // namespace dieselmpc::md

// The FMI/SSP type element of an XML node, shared by the modelDescription reader (xml_io.cpp) and the
// SSP reader (master/system/src/ssp.cpp): both documents spell a variable's type as a child element.
#pragma once

#include <optional>

#include "dieselmpc/md/model_description.hpp"
#include "dieselmpc/xml/xml_dom.hpp"

namespace dieselmpc::md {

// The FMI/SSP type element (<Real>, <Integer>, ...) a node is, if any.
inline std::optional<VarType> type_of(const xmlNode* n) {
  if (xml::is(n, "Real")) return VarType::Real;
  if (xml::is(n, "Integer")) return VarType::Integer;
  if (xml::is(n, "Boolean")) return VarType::Boolean;
  if (xml::is(n, "String")) return VarType::String;
  if (xml::is(n, "Enumeration")) return VarType::Enumeration;
  return std::nullopt;
}

}  // namespace dieselmpc::md

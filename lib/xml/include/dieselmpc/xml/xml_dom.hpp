// Hardened libxml2 reading, shared by every XML file the project parses (model descriptions, SSP
// .ssd/.ssv files): no network, entities never substituted, no external subset fetched, messages kept
// off stderr. Callers refuse a DOCTYPE themselves (doc->intSubset/extSubset) with their own wording.
#pragma once

#include <libxml/tree.h>

#include <filesystem>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

namespace dieselmpc::xml {

// "source:line: message" (line 0 when not tied to a line).
class XmlError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct DocFree {
  void operator()(xmlDoc* d) const { xmlFreeDoc(d); }
};
using DocPtr = std::unique_ptr<xmlDoc, DocFree>;

// Initialises libxml2 once and keeps its messages off stderr on this thread; read_document() calls it.
void prepare_libxml2();
// The whole file as bytes; XmlError "file: no such file" / "file: cannot open".
std::string read_file_bytes(const std::filesystem::path& file);
// Parses with the hardened options; XmlError "source:line: malformed XML: ..." otherwise.
DocPtr read_document(const std::string& xml, const std::string& source);

inline bool is(const xmlNode* n, const char* name) {
  return n && n->type == XML_ELEMENT_NODE && std::string_view(reinterpret_cast<const char*>(n->name)) == name;
}

template <class F>
void each_element(const xmlNode* parent, F f) {
  for (xmlNode* c = parent->children; c; c = c->next)
    if (c->type == XML_ELEMENT_NODE) f(c);
}

// The value of an attribute, or nullopt when the element has none (entity-free documents: the text as written).
inline std::optional<std::string> attribute(const xmlNode* n, const char* name) {
  for (xmlAttr* a = n->properties; a; a = a->next) {
    if (std::string_view(reinterpret_cast<const char*>(a->name)) != name) continue;
    xmlChar* v = xmlNodeListGetString(n->doc, a->children, 1);
    std::string s = v ? reinterpret_cast<const char*>(v) : "";
    xmlFree(v);
    return s;
  }
  return std::nullopt;
}

}  // namespace dieselmpc::xml

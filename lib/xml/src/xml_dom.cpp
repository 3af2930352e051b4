#include "dieselmpc/xml/xml_dom.hpp"

#include <libxml/parser.h>

#include <fstream>
#include <sstream>

namespace dieselmpc::xml {

namespace {

struct CtxtFree {
  void operator()(xmlParserCtxt* c) const { xmlFreeParserCtxt(c); }
};

void quiet_error(void*, xmlErrorPtr) {}

std::string trimmed(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  return s;
}

// XML_PARSE_NONET: no network. Not XML_PARSE_NOENT / DTDLOAD / DTDATTR: entities are not
// substituted and no external subset is fetched.
constexpr int kParseOptions = XML_PARSE_NONET | XML_PARSE_NOCDATA | XML_PARSE_NOERROR | XML_PARSE_NOWARNING;

// No FMI or SSP attribute needs more; longer ones are refused before any rule (or message) sees them.
constexpr std::size_t kMaxAttributeChars = 65536;

// Walks the element tree without recursion (depth is attacker-chosen).
void refuse_long_attributes(const xmlDoc* doc, const std::string& source) {
  const xmlNode* n = xmlDocGetRootElement(const_cast<xmlDoc*>(doc));
  while (n) {
    if (n->type == XML_ELEMENT_NODE)
      for (const xmlAttr* a = n->properties; a; a = a->next) {
        std::size_t chars = 0;
        for (const xmlNode* t = a->children; t; t = t->next)
          if (t->content) chars += xmlStrlen(t->content);
        if (chars > kMaxAttributeChars)
          throw XmlError(source + ":" + std::to_string(xmlGetLineNo(n)) + ": attribute '" +
                         reinterpret_cast<const char*>(a->name) + "' of <" + reinterpret_cast<const char*>(n->name) +
                         "> is " + std::to_string(chars) + " characters long (at most " +
                         std::to_string(kMaxAttributeChars) + " accepted)");
      }
    if (n->children && n->type == XML_ELEMENT_NODE) { n = n->children; continue; }
    while (n && !n->next) n = n->parent && n->parent->type == XML_ELEMENT_NODE ? n->parent : nullptr;
    if (n) n = n->next;
  }
}

}  // namespace

void prepare_libxml2() {
  // Once, before any concurrent use; the error handler is thread-local in libxml2.
  static const bool initialized = (xmlInitParser(), true);
  (void)initialized;
  xmlSetStructuredErrorFunc(nullptr, quiet_error);
}

std::string read_file_bytes(const std::filesystem::path& file) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec)) throw XmlError(file.string() + ": no such file");
  std::ifstream in(file, std::ios::binary);
  if (!in) throw XmlError(file.string() + ": cannot open");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

DocPtr read_document(const std::string& xml, const std::string& source) {
  prepare_libxml2();
  std::unique_ptr<xmlParserCtxt, CtxtFree> ctxt(xmlNewParserCtxt());
  if (!ctxt) throw XmlError(source + ": out of memory creating the XML parser");
  DocPtr doc(xmlCtxtReadMemory(ctxt.get(), xml.data(), static_cast<int>(xml.size()), source.c_str(), nullptr,
                               kParseOptions));
  if (!doc || !ctxt->wellFormed) {
    const xmlError* err = xmlCtxtGetLastError(ctxt.get());
    throw XmlError(source + ":" + std::to_string(err ? err->line : 0) + ": malformed XML: " +
                   trimmed(err && err->message ? err->message : "unknown XML error"));
  }
  refuse_long_attributes(doc.get(), source);
  return doc;
}

}  // namespace dieselmpc::xml

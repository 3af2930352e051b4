#include "dieselmpc/md/xml_dom.hpp"

#include <libxml/parser.h>

#include <fstream>
#include <sstream>

namespace dieselmpc::md::xml {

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
  return doc;
}

}  // namespace dieselmpc::md::xml

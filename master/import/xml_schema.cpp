#include "import/xml_schema.hpp"

#include <libxml/parser.h>
#include <libxml/xmlschemas.h>

#include <memory>

#include "import/archive.hpp"

namespace dieselmpc::master {

namespace {

void collect(void* user, xmlErrorPtr e) {
  auto* out = static_cast<std::vector<std::string>*>(user);
  std::string msg = e && e->message ? e->message : "schema error";
  while (!msg.empty() && (msg.back() == '\n' || msg.back() == ' ')) msg.pop_back();
  out->push_back(std::string(e && e->file ? e->file : "?") + ":" + std::to_string(e ? e->line : 0) + ": " + msg);
}
void quiet(void*, xmlErrorPtr) {}

}  // namespace

std::vector<std::string> validate_xml(const std::filesystem::path& xml, const std::filesystem::path& xsd) {
  static const bool initialized = (xmlInitParser(), true);  // once, before any concurrent use
  (void)initialized;
  xmlSetStructuredErrorFunc(nullptr, quiet);
  if (!std::filesystem::exists(xsd)) throw ImportError(xsd.string() + ": schema not found");
  std::vector<std::string> schema_errors;
  std::unique_ptr<xmlSchemaParserCtxt, decltype(&xmlSchemaFreeParserCtxt)> pctxt(
      xmlSchemaNewParserCtxt(xsd.c_str()), xmlSchemaFreeParserCtxt);
  if (!pctxt) throw ImportError(xsd.string() + ": cannot read the schema");
  xmlSchemaSetParserStructuredErrors(pctxt.get(), collect, &schema_errors);
  std::unique_ptr<xmlSchema, decltype(&xmlSchemaFree)> schema(xmlSchemaParse(pctxt.get()), xmlSchemaFree);
  if (!schema)
    throw ImportError(xsd.string() + ": invalid schema" + (schema_errors.empty() ? "" : ": " + schema_errors.front()));
  std::unique_ptr<xmlDoc, decltype(&xmlFreeDoc)> doc(xmlReadFile(xml.c_str(), nullptr, XML_PARSE_NONET), xmlFreeDoc);
  if (!doc) {
    const xmlError* e = xmlGetLastError();
    throw ImportError(xml.string() + ":" + std::to_string(e ? e->line : 0) + ": malformed XML" +
                      (e && e->message ? std::string(": ") + e->message : ""));
  }
  std::vector<std::string> errors;
  std::unique_ptr<xmlSchemaValidCtxt, decltype(&xmlSchemaFreeValidCtxt)> vctxt(xmlSchemaNewValidCtxt(schema.get()),
                                                                                 xmlSchemaFreeValidCtxt);
  xmlSchemaSetValidStructuredErrors(vctxt.get(), collect, &errors);
  int rc = xmlSchemaValidateDoc(vctxt.get(), doc.get());
  if (rc != 0 && errors.empty()) errors.push_back(xml.string() + ": not valid against " + xsd.filename().string());
  return errors;
}

}  // namespace dieselmpc::master

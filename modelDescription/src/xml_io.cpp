#include "dieselmpc/md/xml_io.hpp"

#include <libxml/parser.h>
#include <libxml/tree.h>
#include <libxml/xmlschemas.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <sstream>

namespace dieselmpc::md {

namespace {

struct DocDeleter {
  void operator()(xmlDoc* d) const { xmlFreeDoc(d); }
};
using DocPtr = std::unique_ptr<xmlDoc, DocDeleter>;

class Ctx {
 public:
  explicit Ctx(std::string file) : file_(std::move(file)) {}
  [[noreturn]] void fail(const xmlNode* n, const std::string& msg) const {
    throw ParseError(file_ + ":" + std::to_string(n ? xmlGetLineNo(n) : 0) + ": " + msg);
  }
  const std::string& file() const { return file_; }

 private:
  std::string file_;
};

bool is(const xmlNode* n, const char* name) {
  return n->type == XML_ELEMENT_NODE && std::strcmp(reinterpret_cast<const char*>(n->name), name) == 0;
}

std::optional<std::string> attr(const xmlNode* n, const char* name) {
  xmlChar* v = xmlGetProp(n, reinterpret_cast<const xmlChar*>(name));
  if (v == nullptr) return std::nullopt;
  std::string s(reinterpret_cast<const char*>(v));
  xmlFree(v);
  return s;
}

std::string attr_or(const xmlNode* n, const char* name, const std::string& def = "") {
  auto v = attr(n, name);
  return v ? *v : def;
}

std::optional<double> attr_real(const Ctx& c, const xmlNode* n, const char* name) {
  auto v = attr(n, name);
  if (!v) return std::nullopt;
  char* end = nullptr;
  errno = 0;
  const double d = std::strtod(v->c_str(), &end);
  if (end == v->c_str() || *end != '\0')
    c.fail(n, std::string("attribute ") + name + "=\"" + *v + "\" is not a number");
  return d;
}

long attr_int(const Ctx& c, const xmlNode* n, const char* name, long def) {
  auto v = attr(n, name);
  if (!v) return def;
  char* end = nullptr;
  const long d = std::strtol(v->c_str(), &end, 10);
  if (end == v->c_str() || *end != '\0')
    c.fail(n, std::string("attribute ") + name + "=\"" + *v + "\" is not an integer");
  return d;
}

bool attr_bool(const Ctx& c, const xmlNode* n, const char* name, bool def) {
  auto v = attr(n, name);
  if (!v) return def;
  if (*v == "true" || *v == "1") return true;
  if (*v == "false" || *v == "0") return false;
  c.fail(n, std::string("attribute ") + name + "=\"" + *v + "\" is not a boolean");
}

std::vector<unsigned> index_list(const Ctx& c, const xmlNode* n, const std::string& text) {
  std::vector<unsigned> out;
  std::istringstream is(text);
  std::string tok;
  while (is >> tok) {
    char* end = nullptr;
    const unsigned long v = std::strtoul(tok.c_str(), &end, 10);
    if (*end != '\0' || tok[0] == '-') c.fail(n, "dependencies entry '" + tok + "' is not an index");
    out.push_back(static_cast<unsigned>(v));
  }
  return out;
}

std::vector<std::string> word_list(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream is(text);
  std::string tok;
  while (is >> tok) out.push_back(tok);
  return out;
}

std::vector<Unknown> unknowns(const Ctx& c, const xmlNode* parent) {
  std::vector<Unknown> out;
  for (const xmlNode* u = parent->children; u; u = u->next) {
    if (!is(u, "Unknown")) continue;
    Unknown x;
    x.line = static_cast<int>(xmlGetLineNo(u));
    const long idx = attr_int(c, u, "index", -1);
    if (idx < 1) c.fail(u, "Unknown without a valid index");
    x.index = static_cast<unsigned>(idx);
    if (auto d = attr(u, "dependencies")) x.dependencies = index_list(c, u, *d);
    if (auto k = attr(u, "dependenciesKind")) x.dependencies_kind = word_list(*k);
    out.push_back(std::move(x));
  }
  return out;
}

ModelDescription from_doc(const Ctx& c, xmlDoc* doc) {
  const xmlNode* root = xmlDocGetRootElement(doc);
  if (root == nullptr || !is(root, "fmiModelDescription"))
    c.fail(root, "the root element is not <fmiModelDescription>");
  ModelDescription md;
  md.fmi_version = attr_or(root, "fmiVersion");
  md.model_name = attr_or(root, "modelName");
  md.guid = attr_or(root, "guid");
  md.description = attr_or(root, "description");
  md.author = attr_or(root, "author");
  md.version = attr_or(root, "version");
  md.generation_tool = attr_or(root, "generationTool");
  md.generation_date_and_time = attr_or(root, "generationDateAndTime");
  md.variable_naming_convention = attr_or(root, "variableNamingConvention");

  for (const xmlNode* n = root->children; n; n = n->next) {
    if (n->type != XML_ELEMENT_NODE) continue;
    if (is(n, "ModelExchange")) {
      md.has_model_exchange = true;
    } else if (is(n, "CoSimulation")) {
      CoSimulation cs;
      cs.model_identifier = attr_or(n, "modelIdentifier");
      cs.needs_execution_tool = attr_bool(c, n, "needsExecutionTool", false);
      cs.can_handle_variable_communication_step_size =
          attr_bool(c, n, "canHandleVariableCommunicationStepSize", false);
      cs.can_interpolate_inputs = attr_bool(c, n, "canInterpolateInputs", false);
      cs.max_output_derivative_order =
          static_cast<int>(attr_int(c, n, "maxOutputDerivativeOrder", 0));
      cs.can_run_asynchronuously = attr_bool(c, n, "canRunAsynchronuously", false);
      cs.can_be_instantiated_only_once_per_process =
          attr_bool(c, n, "canBeInstantiatedOnlyOncePerProcess", false);
      cs.can_not_use_memory_management_functions =
          attr_bool(c, n, "canNotUseMemoryManagementFunctions", false);
      cs.can_get_and_set_fmu_state = attr_bool(c, n, "canGetAndSetFMUstate", false);
      cs.can_serialize_fmu_state = attr_bool(c, n, "canSerializeFMUstate", false);
      cs.provides_directional_derivative = attr_bool(c, n, "providesDirectionalDerivative", false);
      md.co_simulation = cs;
    } else if (is(n, "UnitDefinitions")) {
      for (const xmlNode* u = n->children; u; u = u->next) {
        if (!is(u, "Unit")) continue;
        UnitDefinition def;
        def.name = attr_or(u, "name");
        for (const xmlNode* b = u->children; b; b = b->next) {
          if (is(b, "BaseUnit")) {
            BaseUnit bu;
            bu.kg = static_cast<int>(attr_int(c, b, "kg", 0));
            bu.m = static_cast<int>(attr_int(c, b, "m", 0));
            bu.s = static_cast<int>(attr_int(c, b, "s", 0));
            bu.A = static_cast<int>(attr_int(c, b, "A", 0));
            bu.K = static_cast<int>(attr_int(c, b, "K", 0));
            bu.mol = static_cast<int>(attr_int(c, b, "mol", 0));
            bu.cd = static_cast<int>(attr_int(c, b, "cd", 0));
            bu.rad = static_cast<int>(attr_int(c, b, "rad", 0));
            bu.factor = attr_real(c, b, "factor").value_or(1.0);
            bu.offset = attr_real(c, b, "offset").value_or(0.0);
            def.base_unit = bu;
          } else if (is(b, "DisplayUnit")) {
            DisplayUnit du;
            du.name = attr_or(b, "name");
            du.factor = attr_real(c, b, "factor").value_or(1.0);
            du.offset = attr_real(c, b, "offset").value_or(0.0);
            def.display_units.push_back(du);
          }
        }
        md.unit_definitions.push_back(std::move(def));
      }
    } else if (is(n, "TypeDefinitions")) {
      for (const xmlNode* t = n->children; t; t = t->next) {
        if (!is(t, "SimpleType")) continue;
        SimpleType st;
        st.name = attr_or(t, "name");
        st.description = attr_or(t, "description");
        for (const xmlNode* e = t->children; e; e = e->next) {
          if (e->type != XML_ELEMENT_NODE) continue;
          st.type = reinterpret_cast<const char*>(e->name);
          st.quantity = attr_or(e, "quantity");
          st.unit = attr_or(e, "unit");
          st.display_unit = attr_or(e, "displayUnit");
          st.min = attr_real(c, e, "min");
          st.max = attr_real(c, e, "max");
          st.nominal = attr_real(c, e, "nominal");
        }
        md.type_definitions.push_back(std::move(st));
      }
    } else if (is(n, "LogCategories")) {
      for (const xmlNode* k = n->children; k; k = k->next)
        if (is(k, "Category")) md.log_categories.emplace_back(attr_or(k, "name"), attr_or(k, "description"));
    } else if (is(n, "DefaultExperiment")) {
      DefaultExperiment de;
      de.start_time = attr_real(c, n, "startTime");
      de.stop_time = attr_real(c, n, "stopTime");
      de.tolerance = attr_real(c, n, "tolerance");
      de.step_size = attr_real(c, n, "stepSize");
      md.default_experiment = de;
    } else if (is(n, "ModelVariables")) {
      for (const xmlNode* s = n->children; s; s = s->next) {
        if (!is(s, "ScalarVariable")) continue;
        ScalarVariable v;
        v.line = static_cast<int>(xmlGetLineNo(s));
        v.name = attr_or(s, "name");
        const long vr = attr_int(c, s, "valueReference", -1);
        if (vr < 0 || vr > 0xffffffffL) c.fail(s, "ScalarVariable '" + v.name + "' has no valid valueReference");
        v.value_reference = static_cast<unsigned>(vr);
        v.description = attr_or(s, "description");
        v.causality = attr_or(s, "causality");
        v.variability = attr_or(s, "variability");
        v.initial = attr_or(s, "initial");
        for (const xmlNode* e = s->children; e; e = e->next) {
          if (e->type != XML_ELEMENT_NODE || is(e, "Annotations")) continue;
          v.type = reinterpret_cast<const char*>(e->name);
          v.declared_type = attr_or(e, "declaredType");
          v.quantity = attr_or(e, "quantity");
          v.unit = attr_or(e, "unit");
          v.display_unit = attr_or(e, "displayUnit");
          v.min = attr_real(c, e, "min");
          v.max = attr_real(c, e, "max");
          v.nominal = attr_real(c, e, "nominal");
          v.start = attr(e, "start");
          const long d = attr_int(c, e, "derivative", 0);
          if (d > 0) v.derivative = static_cast<unsigned>(d);
          break;
        }
        if (v.type.empty()) c.fail(s, "ScalarVariable '" + v.name + "' has no type element");
        md.variables.push_back(std::move(v));
      }
    } else if (is(n, "ModelStructure")) {
      for (const xmlNode* e = n->children; e; e = e->next) {
        if (is(e, "Outputs")) md.outputs = unknowns(c, e);
        else if (is(e, "Derivatives")) md.derivatives = unknowns(c, e);
        else if (is(e, "InitialUnknowns")) md.initial_unknowns = unknowns(c, e);
      }
    }
  }
  return md;
}

// Collects libxml2's structured errors for one context (no global handlers touched).
void collect_error(void* user, const xmlError* err) {
  auto* out = static_cast<std::vector<std::string>*>(user);
  std::string msg = err->message ? err->message : "unknown error";
  while (!msg.empty() && (msg.back() == '\n' || msg.back() == ' ')) msg.pop_back();
  out->push_back(std::string(err->file ? err->file : "") + ":" + std::to_string(err->line) + ": " + msg);
}

void collect_error_nc(void* user, xmlError* err) { collect_error(user, err); }

}  // namespace

ModelDescription parse_model_description_file(const std::filesystem::path& file) {
  // Checked here so that libxml2's I/O layer does not print its own warning to stderr.
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec))
    throw ParseError(file.string() + ": no such file");
  xmlParserCtxtPtr pctx = xmlNewParserCtxt();
  if (pctx == nullptr) throw ParseError(file.string() + ": cannot create an XML parser");
  DocPtr doc(xmlCtxtReadFile(pctx, file.c_str(), nullptr, XML_PARSE_NONET | XML_PARSE_NOERROR | XML_PARSE_NOWARNING));
  std::string reason;
  if (!doc) {
    const xmlError* e = xmlCtxtGetLastError(pctx);
    reason = file.string() + ":" + std::to_string(e ? e->line : 0) + ": " +
             (e && e->message ? std::string(e->message) : std::string("cannot read or parse the file"));
    while (!reason.empty() && reason.back() == '\n') reason.pop_back();
  }
  xmlFreeParserCtxt(pctx);
  if (!doc) throw ParseError(reason);
  return from_doc(Ctx(file.string()), doc.get());
}

ModelDescription parse_model_description_string(const std::string& xml,
                                                const std::string& name_for_errors) {
  xmlParserCtxtPtr pctx = xmlNewParserCtxt();
  if (pctx == nullptr) throw ParseError(name_for_errors + ": cannot create an XML parser");
  DocPtr doc(xmlCtxtReadMemory(pctx, xml.data(), static_cast<int>(xml.size()), name_for_errors.c_str(),
                               nullptr, XML_PARSE_NONET | XML_PARSE_NOERROR | XML_PARSE_NOWARNING));
  std::string reason;
  if (!doc) {
    const xmlError* e = xmlCtxtGetLastError(pctx);
    reason = name_for_errors + ":" + std::to_string(e ? e->line : 0) + ": " +
             (e && e->message ? std::string(e->message) : std::string("cannot parse"));
    while (!reason.empty() && reason.back() == '\n') reason.pop_back();
  }
  xmlFreeParserCtxt(pctx);
  if (!doc) throw ParseError(reason);
  return from_doc(Ctx(name_for_errors), doc.get());
}

std::vector<std::string> validate_against_schema(const std::filesystem::path& xml_file,
                                                 const std::filesystem::path& xsd_file) {
  std::vector<std::string> schema_errors;
  xmlSchemaParserCtxtPtr pc = xmlSchemaNewParserCtxt(xsd_file.c_str());
  if (pc == nullptr) throw ParseError(xsd_file.string() + ": cannot open the schema");
  xmlSchemaSetParserStructuredErrors(pc, collect_error_nc, &schema_errors);
  xmlSchemaPtr schema = xmlSchemaParse(pc);
  xmlSchemaFreeParserCtxt(pc);
  if (schema == nullptr) {
    std::string all;
    for (const auto& e : schema_errors) all += "\n  " + e;
    throw ParseError(xsd_file.string() + ": cannot load the schema" + all);
  }
  std::vector<std::string> errors;
  xmlSchemaValidCtxtPtr vc = xmlSchemaNewValidCtxt(schema);
  if (vc == nullptr) {
    xmlSchemaFree(schema);
    throw ParseError("cannot create a schema validation context");
  }
  xmlSchemaSetValidStructuredErrors(vc, collect_error_nc, &errors);
  const int rc = xmlSchemaValidateFile(vc, xml_file.c_str(), 0);
  xmlSchemaFreeValidCtxt(vc);
  xmlSchemaFree(schema);
  if (rc != 0 && errors.empty())
    errors.push_back(xml_file.string() + ": validation failed (libxml2 code " + std::to_string(rc) + ")");
  return errors;
}

}  // namespace dieselmpc::md

#include "dieselmpc/md/xml_io.hpp"

#include "dieselmpc/md/xml_type.hpp"
#include "dieselmpc/xml/xml_dom.hpp"

#include <libxml/parser.h>
#include <libxml/tree.h>
#include <libxml/xmlschemas.h>

#include <charconv>
#include <cstring>
#include <fstream>
#include <memory>
#include <sstream>

namespace dieselmpc::md {

namespace {

using xml::attribute;
using xml::DocPtr;
using xml::each_element;
using xml::is;

std::string trimmed(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  return s;
}

class Reader {
 public:
  explicit Reader(std::string source) : src_(std::move(source)) {}

  // "<file>:<line>: <what> (in <Element>)"
  [[noreturn]] void fail(const xmlNode* n, const std::string& msg) const {
    throw ParseError(src_ + ":" + std::to_string(n ? xmlGetLineNo(n) : 0) + ": " + msg +
                     (n ? " (in <" + std::string(reinterpret_cast<const char*>(n->name)) + ">)" : ""));
  }

  static std::string text(const xmlNode* n, const char* name) { return attribute(n, name).value_or(""); }
  std::string required(const xmlNode* n, const char* name) const {
    auto v = attribute(n, name);
    if (!v) fail(n, std::string("missing required attribute '") + name + "'");
    return *v;
  }
  std::optional<double> real(const xmlNode* n, const char* name) const {
    auto v = attribute(n, name);
    if (!v) return std::nullopt;
    double d = 0;
    const char* b = v->data();
    const char* e = b + v->size();
    while (b < e && *b == ' ') ++b;
    if (b < e && *b == '+') ++b;
    auto [p, ec] = std::from_chars(b, e, d);
    while (p < e && *p == ' ') ++p;
    if (ec != std::errc() || p != e) fail(n, std::string("attribute ") + name + "=\"" + *v + "\" is not a number");
    return d;
  }
  std::optional<long long> integer(const xmlNode* n, const char* name) const {
    auto v = attribute(n, name);
    if (!v) return std::nullopt;
    long long d = 0;
    const char* b = v->data();
    const char* e = b + v->size();
    if (b < e && *b == '+') ++b;
    auto [p, ec] = std::from_chars(b, e, d);
    if (ec != std::errc() || p != e) fail(n, std::string("attribute ") + name + "=\"" + *v + "\" is not an integer");
    return d;
  }
  std::optional<bool> boolean(const xmlNode* n, const char* name) const {
    auto v = attribute(n, name);
    if (!v) return std::nullopt;
    if (*v == "true" || *v == "1") return true;
    if (*v == "false" || *v == "0") return false;
    fail(n, std::string("attribute ") + name + "=\"" + *v + "\" is not a boolean");
  }
  std::vector<unsigned> index_list(const xmlNode* n, const std::string& text) const {
    std::vector<unsigned> out;
    std::istringstream is(text);
    std::string tok;
    while (is >> tok) {
      unsigned v = 0;
      auto [p, ec] = std::from_chars(tok.data(), tok.data() + tok.size(), v);
      if (ec != std::errc() || p != tok.data() + tok.size() || v == 0)
        fail(n, "'" + tok + "' in dependencies is not a positive index");
      out.push_back(v);
    }
    return out;
  }

 private:
  std::string src_;
};


std::vector<Unknown> read_unknowns(const Reader& r, const xmlNode* list) {
  std::vector<Unknown> out;
  each_element(list, [&](xmlNode* u) {
    if (!is(u, "Unknown")) r.fail(u, "unexpected element (only <Unknown> belongs here)");
    Unknown k;
    k.line = xmlGetLineNo(u);
    auto idx = r.integer(u, "index");
    if (!idx) r.fail(u, "missing required attribute 'index'");
    if (*idx < 1) r.fail(u, "index=\"" + std::to_string(*idx) + "\" must be 1 or more");
    k.index = static_cast<std::size_t>(*idx);
    if (auto d = attribute(u, "dependencies")) k.dependencies = r.index_list(u, *d);
    if (auto d = attribute(u, "dependenciesKind")) {
      std::istringstream is(*d);
      std::string tok;
      while (is >> tok) k.dependencies_kind.push_back(tok);
    }
    out.push_back(std::move(k));
  });
  return out;
}

// Parsing refuses only what makes the document unreadable or ambiguous to an importer (no DTD,
// FMI 2.0 only, required identifiers, readable values, known type elements). All FMI rules
// beyond that are left to check_semantics(), so `dieselmpc check` can report all of them at once
// and the importer can choose between warning and refusing.
ModelDescription parse_doc(xmlDoc* doc, const std::string& source) {
  Reader r(source);
  if (doc->intSubset || doc->extSubset) {
    // FMI model descriptions have no DTD; refusing it closes the door on entity tricks (XXE,
    // entity expansion bombs) whatever libxml2's defaults are.
    r.fail(nullptr, "a DOCTYPE declaration is not allowed in modelDescription.xml (external/internal entities are "
                    "never resolved)");
  }
  xmlNode* root = xmlDocGetRootElement(doc);
  if (!root || !is(root, "fmiModelDescription")) r.fail(root, "the root element must be <fmiModelDescription>");
  ModelDescription md;
  md.source = source;
  md.has_model_structure = false;
  md.fmi_version = r.required(root, "fmiVersion");
  if (md.fmi_version != "2.0") r.fail(root, "fmiVersion=\"" + md.fmi_version + "\": only FMI 2.0 is supported");
  md.model_name = Reader::text(root, "modelName");  // required by the schema; the checker says so
  md.guid = Reader::text(root, "guid");
  md.description = Reader::text(root, "description");
  md.author = Reader::text(root, "author");
  md.version = Reader::text(root, "version");
  md.generation_tool = Reader::text(root, "generationTool");
  md.generation_date_and_time = Reader::text(root, "generationDateAndTime");
  md.variable_naming_convention = Reader::text(root, "variableNamingConvention");
  md.number_of_event_indicators = static_cast<int>(r.integer(root, "numberOfEventIndicators").value_or(0));

  bool have_variables = false;
  each_element(root, [&](xmlNode* e) {
    if (is(e, "ModelExchange")) {
      md.has_model_exchange = true;
    } else if (is(e, "CoSimulation")) {
      CoSimulation c;
      c.line = xmlGetLineNo(e);
      c.model_identifier = r.required(e, "modelIdentifier");
      c.needs_execution_tool = r.boolean(e, "needsExecutionTool").value_or(false);
      c.can_handle_variable_communication_step_size =
          r.boolean(e, "canHandleVariableCommunicationStepSize").value_or(false);
      c.can_interpolate_inputs = r.boolean(e, "canInterpolateInputs").value_or(false);
      c.max_output_derivative_order = static_cast<int>(r.integer(e, "maxOutputDerivativeOrder").value_or(0));
      c.can_run_asynchronuously = r.boolean(e, "canRunAsynchronuously").value_or(false);
      c.can_be_instantiated_only_once_per_process =
          r.boolean(e, "canBeInstantiatedOnlyOncePerProcess").value_or(false);
      c.can_not_use_memory_management_functions =
          r.boolean(e, "canNotUseMemoryManagementFunctions").value_or(false);
      c.can_get_and_set_fmu_state = r.boolean(e, "canGetAndSetFMUstate").value_or(false);
      c.can_serialize_fmu_state = r.boolean(e, "canSerializeFMUstate").value_or(false);
      c.provides_directional_derivative = r.boolean(e, "providesDirectionalDerivative").value_or(false);
      md.co_simulation = c;
    } else if (is(e, "UnitDefinitions")) {
      each_element(e, [&](xmlNode* u) {
        if (!is(u, "Unit")) r.fail(u, "unexpected element (only <Unit> belongs here)");
        UnitDefinition unit;
        unit.line = xmlGetLineNo(u);
        unit.name = r.required(u, "name");
        each_element(u, [&](xmlNode* b) {
          if (is(b, "BaseUnit")) {
            BaseUnit bu;
            bu.kg = static_cast<int>(r.integer(b, "kg").value_or(0));
            bu.m = static_cast<int>(r.integer(b, "m").value_or(0));
            bu.s = static_cast<int>(r.integer(b, "s").value_or(0));
            bu.A = static_cast<int>(r.integer(b, "A").value_or(0));
            bu.K = static_cast<int>(r.integer(b, "K").value_or(0));
            bu.mol = static_cast<int>(r.integer(b, "mol").value_or(0));
            bu.cd = static_cast<int>(r.integer(b, "cd").value_or(0));
            bu.rad = static_cast<int>(r.integer(b, "rad").value_or(0));
            bu.factor = r.real(b, "factor").value_or(1.0);
            bu.offset = r.real(b, "offset").value_or(0.0);
            unit.base_unit = bu;
          } else if (is(b, "DisplayUnit")) {
            DisplayUnit d;
            d.name = r.required(b, "name");
            d.factor = r.real(b, "factor").value_or(1.0);
            d.offset = r.real(b, "offset").value_or(0.0);
            unit.display_units.push_back(d);
          }
        });
        md.unit_definitions.push_back(std::move(unit));
      });
    } else if (is(e, "TypeDefinitions")) {
      each_element(e, [&](xmlNode* t) {
        if (!is(t, "SimpleType")) r.fail(t, "unexpected element (only <SimpleType> belongs here)");
        SimpleType st;
        st.line = xmlGetLineNo(t);
        st.name = r.required(t, "name");
        st.description = Reader::text(t, "description");
        bool typed = false;
        each_element(t, [&](xmlNode* k) {
          if (is(k, "Annotations")) return;
          typed = true;
          auto ty = type_of(k);
          if (!ty) r.fail(k, "unknown type element");
          st.type = *ty;
          st.quantity = Reader::text(k, "quantity");
          st.unit = Reader::text(k, "unit");
          st.display_unit = Reader::text(k, "displayUnit");
          if (st.type == VarType::Real || st.type == VarType::Integer || st.type == VarType::Enumeration) {
            st.min = r.real(k, "min");
            st.max = r.real(k, "max");
          }
          if (st.type == VarType::Real) st.nominal = r.real(k, "nominal");
        });
        if (!typed) r.fail(t, "SimpleType without a type element");
        md.type_definitions.push_back(std::move(st));
      });
    } else if (is(e, "LogCategories")) {
      each_element(e, [&](xmlNode* c) {
        md.log_categories.emplace_back(r.required(c, "name"), Reader::text(c, "description"));
      });
    } else if (is(e, "DefaultExperiment")) {
      DefaultExperiment d;
      d.start_time = r.real(e, "startTime");
      d.stop_time = r.real(e, "stopTime");
      d.tolerance = r.real(e, "tolerance");
      d.step_size = r.real(e, "stepSize");
      md.default_experiment = d;
    } else if (is(e, "ModelVariables")) {
      have_variables = true;
      each_element(e, [&](xmlNode* sv) {
        if (!is(sv, "ScalarVariable")) r.fail(sv, "unexpected element (only <ScalarVariable> belongs here)");
        ScalarVariable v;
        v.line = xmlGetLineNo(sv);
        v.index = md.variables.size() + 1;
        v.name = r.required(sv, "name");
        auto vr = r.integer(sv, "valueReference");
        if (!vr) r.fail(sv, "variable '" + v.name + "': missing required attribute 'valueReference'");
        if (*vr < 0 || *vr > 0xFFFFFFFFll) r.fail(sv, "variable '" + v.name + "': valueReference out of range");
        v.value_reference = static_cast<unsigned>(*vr);
        v.description = Reader::text(sv, "description");
        v.causality = attribute(sv, "causality").value_or("local");
        v.variability = attribute(sv, "variability").value_or("continuous");
        v.initial = Reader::text(sv, "initial");
        xmlNode* te = nullptr;
        each_element(sv, [&](xmlNode* k) {
          if (is(k, "Annotations")) return;
          if (te) r.fail(k, "variable '" + v.name + "' has more than one type element");
          te = k;
        });
        if (!te) r.fail(sv, "variable '" + v.name + "' has no type element (Real, Integer, ...)");
        auto ty = type_of(te);
        if (!ty) r.fail(te, "variable '" + v.name + "': unknown type element");
        v.type = *ty;
        v.declared_type = Reader::text(te, "declaredType");
        v.quantity = Reader::text(te, "quantity");
        v.unit = Reader::text(te, "unit");
        v.display_unit = Reader::text(te, "displayUnit");
        v.start = attribute(te, "start");
        if (v.type == VarType::Real || v.type == VarType::Integer || v.type == VarType::Enumeration) {
          v.min = r.real(te, "min");
          v.max = r.real(te, "max");
        }
        if (v.type == VarType::Real) {
          v.nominal = r.real(te, "nominal");
          if (auto d = r.integer(te, "derivative")) {
            if (*d < 1 || *d > 0xFFFFFFFFll) r.fail(te, "variable '" + v.name + "': derivative must be a 1-based index");
            v.derivative = static_cast<unsigned>(*d);
          }
        }
        md.by_name.emplace(v.name, md.variables.size());  // keeps the first of duplicates
        md.variables.push_back(std::move(v));
      });
    } else if (is(e, "ModelStructure")) {
      md.has_model_structure = true;
      each_element(e, [&](xmlNode* l) {
        if (is(l, "Outputs")) md.outputs = read_unknowns(r, l);
        else if (is(l, "Derivatives")) md.derivatives = read_unknowns(r, l);
        else if (is(l, "InitialUnknowns")) md.initial_unknowns = read_unknowns(r, l);
        else r.fail(l, "unexpected element in ModelStructure");
      });
    }
  });
  if (!have_variables) r.fail(root, "missing <ModelVariables>");
  return md;
}

// The shared hardened reader, with this file's error type.
DocPtr read_document(const std::string& xml, const std::string& source) {
  try {
    return xml::read_document(xml, source);
  } catch (const xml::XmlError& e) {
    throw ParseError(e.what());
  }
}

std::string read_bytes(const std::filesystem::path& file) {
  try {
    return xml::read_file_bytes(file);
  } catch (const xml::XmlError& e) {
    throw ParseError(e.what());
  }
}

void collect(void* user, xmlErrorPtr e) {
  auto* out = static_cast<std::vector<std::string>*>(user);
  out->push_back(std::string(e && e->file ? e->file : "?") + ":" + std::to_string(e ? e->line : 0) + ": " +
                 trimmed(e && e->message ? e->message : "schema error"));
}

}  // namespace

ModelDescription parse_model_description_string(const std::string& xml, const std::string& name_for_errors) {
  if (xml.size() > (1u << 30)) throw ParseError(name_for_errors + ": larger than 1 GiB");
  auto doc = read_document(xml, name_for_errors);
  return parse_doc(doc.get(), name_for_errors);
}

ModelDescription parse_model_description_file(const std::filesystem::path& file) {
  return parse_model_description_string(read_bytes(file), file.string());
}

std::vector<std::string> validate_against_schema(const std::filesystem::path& xml_file,
                                                 const std::filesystem::path& xsd_file) {
  xml::prepare_libxml2();
  if (!std::filesystem::exists(xsd_file)) throw ParseError(xsd_file.string() + ": schema not found");
  std::vector<std::string> schema_errors;
  std::unique_ptr<xmlSchemaParserCtxt, decltype(&xmlSchemaFreeParserCtxt)> pctxt(
      xmlSchemaNewParserCtxt(xsd_file.c_str()), xmlSchemaFreeParserCtxt);
  if (!pctxt) throw ParseError(xsd_file.string() + ": cannot read the schema");
  xmlSchemaSetParserStructuredErrors(pctxt.get(), collect, &schema_errors);
  std::unique_ptr<xmlSchema, decltype(&xmlSchemaFree)> schema(xmlSchemaParse(pctxt.get()), xmlSchemaFree);
  if (!schema)
    throw ParseError(xsd_file.string() + ": invalid schema" +
                     (schema_errors.empty() ? "" : ": " + schema_errors.front()));
  // The document is read with the same hardened options as the parser (no network, no DTD
  // loading), never by the schema validator's own file reader.
  auto doc = read_document(read_bytes(xml_file), xml_file.string());
  std::vector<std::string> errors;
  std::unique_ptr<xmlSchemaValidCtxt, decltype(&xmlSchemaFreeValidCtxt)> vctxt(xmlSchemaNewValidCtxt(schema.get()),
                                                                                 xmlSchemaFreeValidCtxt);
  if (!vctxt) throw ParseError("cannot create a schema validation context");
  xmlSchemaSetValidStructuredErrors(vctxt.get(), collect, &errors);
  const int rc = xmlSchemaValidateDoc(vctxt.get(), doc.get());
  if (rc != 0 && errors.empty())
    errors.push_back(xml_file.string() + ": not valid against " + xsd_file.filename().string());
  return errors;
}

}  // namespace dieselmpc::md

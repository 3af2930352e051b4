#include "import/model_description.hpp"

#include <libxml/parser.h>
#include <libxml/tree.h>

#include <charconv>
#include <cstring>
#include <fstream>
#include <memory>
#include <sstream>

namespace dieselmpc::master {

const char* to_string(VarType t) {
  switch (t) {
    case VarType::Real: return "Real";
    case VarType::Integer: return "Integer";
    case VarType::Boolean: return "Boolean";
    case VarType::String: return "String";
    case VarType::Enumeration: return "Enumeration";
  }
  return "?";
}

const ScalarVariable* ModelDescription::find(const std::string& name) const {
  auto it = by_name.find(name);
  return it == by_name.end() ? nullptr : &variables[it->second];
}
const Unit* ModelDescription::find_unit(const std::string& name) const {
  for (const auto& u : units)
    if (u.name == name) return &u;
  return nullptr;
}
const SimpleType* ModelDescription::find_type(const std::string& name) const {
  for (const auto& t : types)
    if (t.name == name) return &t;
  return nullptr;
}
std::string ModelDescription::effective_unit(const ScalarVariable& v) const {
  if (!v.unit.empty()) return v.unit;
  if (!v.declared_type.empty())
    if (const auto* t = find_type(v.declared_type)) return t->unit;
  return "";
}

std::string default_initial(const std::string& c, const std::string& v) {
  // FMI 2.0 section 2.2.7, the table of defaults for `initial`.
  if (c == "parameter") return "exact";
  if (c == "calculatedParameter") return "calculated";
  if (c == "input" || c == "independent") return "";
  if (v == "constant") return "exact";  // output or local
  if (c == "output" || c == "local") return "calculated";
  return "";
}

std::string ModelDescription::effective_initial(const ScalarVariable& v) const {
  return v.initial.empty() ? default_initial(v.causality, v.variability) : v.initial;
}

namespace {

struct DocFree {
  void operator()(xmlDoc* d) const { xmlFreeDoc(d); }
};
struct CtxtFree {
  void operator()(xmlParserCtxt* c) const { xmlFreeParserCtxt(c); }
};

void quiet_error(void*, xmlErrorPtr) {}

class Reader {
public:
  explicit Reader(std::string source) : src_(std::move(source)) {}

  [[noreturn]] void fail(const xmlNode* n, const std::string& msg) const {
    throw ImportError(src_ + ":" + std::to_string(n ? xmlGetLineNo(n) : 0) + ": " +
                      (n ? "<" + std::string(reinterpret_cast<const char*>(n->name)) + ">: " : "") + msg);
  }

  static std::optional<std::string> attr(const xmlNode* n, const char* name) {
    for (xmlAttr* a = n->properties; a; a = a->next) {
      if (std::strcmp(reinterpret_cast<const char*>(a->name), name) != 0) continue;
      xmlChar* v = xmlNodeListGetString(n->doc, a->children, 1);
      std::string s = v ? reinterpret_cast<const char*>(v) : "";
      xmlFree(v);
      return s;
    }
    return std::nullopt;
  }
  std::string required(const xmlNode* n, const char* name) const {
    auto v = attr(n, name);
    if (!v) fail(n, std::string("missing required attribute '") + name + "'");
    return *v;
  }
  std::optional<double> real(const xmlNode* n, const char* name) const {
    auto v = attr(n, name);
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
    auto v = attr(n, name);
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
    auto v = attr(n, name);
    if (!v) return std::nullopt;
    if (*v == "true" || *v == "1") return true;
    if (*v == "false" || *v == "0") return false;
    fail(n, std::string("attribute ") + name + "=\"" + *v + "\" is not a boolean");
  }
  std::vector<std::size_t> index_list(const xmlNode* n, const std::string& text) const {
    std::vector<std::size_t> out;
    std::istringstream is(text);
    std::string tok;
    while (is >> tok) {
      std::size_t v = 0;
      auto [p, ec] = std::from_chars(tok.data(), tok.data() + tok.size(), v);
      if (ec != std::errc() || p != tok.data() + tok.size() || v == 0)
        fail(n, "'" + tok + "' in dependencies is not a positive index");
      out.push_back(v);
    }
    return out;
  }

  const std::string& source() const { return src_; }

private:
  std::string src_;
};

bool is(const xmlNode* n, const char* name) {
  return n->type == XML_ELEMENT_NODE && std::strcmp(reinterpret_cast<const char*>(n->name), name) == 0;
}

template <class F>
void each_element(const xmlNode* parent, F f) {
  for (xmlNode* c = parent->children; c; c = c->next)
    if (c->type == XML_ELEMENT_NODE) f(c);
}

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
    if (auto d = Reader::attr(u, "dependencies")) k.dependencies = r.index_list(u, *d);
    if (auto d = Reader::attr(u, "dependenciesKind")) {
      std::istringstream is(*d);
      std::string tok;
      while (is >> tok) k.dependencies_kind.push_back(tok);
    }
    out.push_back(std::move(k));
  });
  return out;
}

ModelDescription parse_doc(xmlDoc* doc, const std::string& source) {
  Reader r(source);
  if (doc->intSubset || doc->extSubset) {
    // FMI model descriptions have no DTD; refusing it closes the door on entity tricks (XXE,
    // entity expansion bombs) whatever libxml2's defaults are.
    r.fail(nullptr, "a DOCTYPE declaration is not allowed in modelDescription.xml (external/internal entities are "
                    "never resolved)");
  }
  xmlNode* root = xmlDocGetRootElement(doc);
  if (!root || !is(root, "fmiModelDescription"))
    r.fail(root, "the root element must be <fmiModelDescription>");
  ModelDescription md;
  md.source = source;
  md.fmi_version = r.required(root, "fmiVersion");
  if (md.fmi_version != "2.0")
    r.fail(root, "fmiVersion=\"" + md.fmi_version + "\": only FMI 2.0 is supported");
  md.model_name = r.required(root, "modelName");
  md.guid = r.required(root, "guid");
  md.description = Reader::attr(root, "description").value_or("");
  md.generation_tool = Reader::attr(root, "generationTool").value_or("");
  md.generation_date_and_time = Reader::attr(root, "generationDateAndTime").value_or("");
  md.variable_naming_convention = Reader::attr(root, "variableNamingConvention").value_or("flat");
  md.number_of_event_indicators = static_cast<int>(r.integer(root, "numberOfEventIndicators").value_or(0));

  bool have_variables = false;
  each_element(root, [&](xmlNode* e) {
    if (is(e, "ModelExchange")) {
      md.has_model_exchange = true;
    } else if (is(e, "CoSimulation")) {
      CoSimulationCaps c;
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
        Unit unit;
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
        md.units.push_back(std::move(unit));
      });
    } else if (is(e, "TypeDefinitions")) {
      each_element(e, [&](xmlNode* t) {
        if (!is(t, "SimpleType")) r.fail(t, "unexpected element (only <SimpleType> belongs here)");
        SimpleType st;
        st.line = xmlGetLineNo(t);
        st.name = r.required(t, "name");
        bool typed = false;
        each_element(t, [&](xmlNode* k) {
          typed = true;
          if (is(k, "Real")) st.type = VarType::Real;
          else if (is(k, "Integer")) st.type = VarType::Integer;
          else if (is(k, "Boolean")) st.type = VarType::Boolean;
          else if (is(k, "String")) st.type = VarType::String;
          else if (is(k, "Enumeration")) st.type = VarType::Enumeration;
          else r.fail(k, "unknown type element");
          st.unit = Reader::attr(k, "unit").value_or("");
          st.display_unit = Reader::attr(k, "displayUnit").value_or("");
        });
        if (!typed) r.fail(t, "SimpleType without a type element");
        md.types.push_back(std::move(st));
      });
    } else if (is(e, "LogCategories")) {
      each_element(e, [&](xmlNode* c) { md.log_categories.push_back(r.required(c, "name")); });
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
        v.value_reference = static_cast<std::uint32_t>(*vr);
        v.description = Reader::attr(sv, "description").value_or("");
        v.causality = Reader::attr(sv, "causality").value_or("local");
        v.variability = Reader::attr(sv, "variability").value_or("continuous");
        v.initial = Reader::attr(sv, "initial").value_or("");
        xmlNode* te = nullptr;
        each_element(sv, [&](xmlNode* k) {
          if (is(k, "Annotations")) return;
          if (te) r.fail(k, "variable '" + v.name + "' has more than one type element");
          te = k;
        });
        if (!te) r.fail(sv, "variable '" + v.name + "' has no type element (Real, Integer, ...)");
        if (is(te, "Real")) v.type = VarType::Real;
        else if (is(te, "Integer")) v.type = VarType::Integer;
        else if (is(te, "Boolean")) v.type = VarType::Boolean;
        else if (is(te, "String")) v.type = VarType::String;
        else if (is(te, "Enumeration")) v.type = VarType::Enumeration;
        else r.fail(te, "variable '" + v.name + "': unknown type element");
        v.declared_type = Reader::attr(te, "declaredType").value_or("");
        v.unit = Reader::attr(te, "unit").value_or("");
        v.display_unit = Reader::attr(te, "displayUnit").value_or("");
        v.start = Reader::attr(te, "start");
        if (v.type == VarType::Real || v.type == VarType::Integer || v.type == VarType::Enumeration) {
          v.min = r.real(te, "min");
          v.max = r.real(te, "max");
        }
        if (v.type == VarType::Real) {
          v.nominal = r.real(te, "nominal");
          if (auto d = r.integer(te, "derivative")) {
            if (*d < 1) r.fail(te, "variable '" + v.name + "': derivative must be a 1-based index");
            v.derivative = static_cast<std::uint32_t>(*d);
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

ModelDescription parse_bytes(const std::string& xml, const std::string& source) {
  static const bool initialized = (xmlInitParser(), true);  // once, before any concurrent use
  (void)initialized;
  // Thread-local in libxml2: keeps messages off stderr; the context's last error gives the text.
  xmlSetStructuredErrorFunc(nullptr, quiet_error);
  std::unique_ptr<xmlParserCtxt, CtxtFree> ctxt(xmlNewParserCtxt());
  if (!ctxt) throw ImportError(source + ": out of memory creating the XML parser");
  // XML_PARSE_NONET: no network. Not XML_PARSE_NOENT / DTDLOAD / DTDATTR: entities are not
  // substituted and no external subset is fetched.
  int opts = XML_PARSE_NONET | XML_PARSE_NOCDATA;
  std::unique_ptr<xmlDoc, DocFree> doc(
      xmlCtxtReadMemory(ctxt.get(), xml.data(), static_cast<int>(xml.size()), source.c_str(), nullptr, opts));
  if (!doc || !ctxt->wellFormed) {
    const xmlError* err = xmlCtxtGetLastError(ctxt.get());
    std::string msg = err && err->message ? err->message : "unknown XML error";
    while (!msg.empty() && (msg.back() == '\n' || msg.back() == ' ')) msg.pop_back();
    throw ImportError(source + ":" + std::to_string(err ? err->line : 0) + ": malformed XML: " + msg);
  }
  return parse_doc(doc.get(), source);
}

}  // namespace

ModelDescription parse_model_description_text(const std::string& xml, const std::string& source) {
  if (xml.size() > (1u << 30)) throw ImportError(source + ": larger than 1 GiB");
  return parse_bytes(xml, source);
}

ModelDescription parse_model_description(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw ImportError(file.string() + ": cannot open");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_model_description_text(ss.str(), file.string());
}

}  // namespace dieselmpc::master

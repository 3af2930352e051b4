#include "dieselmpc/system/ssp.hpp"

#include "dieselmpc/md/xml_type.hpp"
#include "dieselmpc/xml/xml_dom.hpp"

#include <libxml/parser.h>
#include <libxml/tree.h>

#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <memory>
#include <set>
#include <sstream>

namespace fs = std::filesystem;

namespace dieselmpc::master {

namespace {

using xml::attribute;
using xml::each_element;
using xml::is;
using md::type_of;

struct Doc {
  xml::DocPtr doc;
  std::string file;
};

// The project's hardened libxml2 reading (dieselmpc/xml/xml_dom.hpp), with this file's error type.
Doc read_xml(const fs::path& file) {
  Doc d;
  d.file = file.string();
  try {
    d.doc = xml::read_document(xml::read_file_bytes(file), d.file);
  } catch (const xml::XmlError& e) {
    throw SystemError(e.what());
  }
  if (d.doc->intSubset || d.doc->extSubset)
    throw SystemError(d.file + ": a DOCTYPE declaration is not allowed (entities are never resolved)");
  return d;
}

class R {
public:
  explicit R(std::string file) : file_(std::move(file)) {}
  [[noreturn]] void fail(const xmlNode* n, const std::string& msg) const {
    throw SystemError(file_ + ":" + std::to_string(n ? xmlGetLineNo(n) : 0) + ": " +
                      (n ? "<" + std::string(reinterpret_cast<const char*>(n->name)) + ">: " : "") + msg);
  }
  std::string where(const xmlNode* n) const { return file_ + ":" + std::to_string(xmlGetLineNo(n)); }
  std::string required(const xmlNode* n, const char* name) const {
    auto v = attribute(n, name);
    if (!v) fail(n, std::string("missing required attribute '") + name + "'");
    return *v;
  }
  std::optional<double> real(const xmlNode* n, const char* name) const {
    auto v = attribute(n, name);
    if (!v) return std::nullopt;
    std::string s = *v;
    std::size_t b = s.find_first_not_of(" \t"), e = s.find_last_not_of(" \t");
    if (b == std::string::npos) fail(n, std::string("attribute ") + name + " is empty");
    s = s.substr(b, e - b + 1);
    if (!s.empty() && s[0] == '+') s.erase(0, 1);
    double d = 0;
    auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), d);
    if (ec != std::errc() || p != s.data() + s.size())
      fail(n, std::string("attribute ") + name + "=\"" + *v + "\" is not a number");
    return d;
  }
  const std::string& file() const { return file_; }

private:
  std::string file_;
};

std::string local(const xmlNode* n) { return reinterpret_cast<const char*>(n->name); }

std::vector<SspConnector> read_connectors(const R& r, const xmlNode* list) {
  std::vector<SspConnector> out;
  std::set<std::string> names;
  static const std::set<std::string> kinds{"input", "output", "parameter", "calculatedParameter", "inout"};
  each_element(list, [&](xmlNode* c) {
    if (!is(c, "Connector")) r.fail(c, "unexpected element in Connectors");
    SspConnector k;
    k.line = xmlGetLineNo(c);
    k.name = r.required(c, "name");
    k.kind = r.required(c, "kind");
    if (!kinds.count(k.kind)) r.fail(c, "connector '" + k.name + "': kind=\"" + k.kind + "\" is not an SSP kind");
    if (!names.insert(k.name).second) r.fail(c, "connector '" + k.name + "' is declared twice");
    each_element(c, [&](xmlNode* t) {
      if (auto ty = type_of(t)) {
        k.type = ty;
        k.unit = attribute(t, "unit").value_or("");
      } else if (is(t, "Binary")) {
        r.fail(t, "connector '" + k.name + "': Binary connectors are not supported");
      }
    });
    out.push_back(std::move(k));
  });
  return out;
}

void read_units(const R& r, const xmlNode* units, std::map<std::string, Unit>& out) {
  each_element(units, [&](xmlNode* u) {
    if (!is(u, "Unit")) return;
    Unit unit;
    unit.name = r.required(u, "name");
    unit.line = xmlGetLineNo(u);
    each_element(u, [&](xmlNode* b) {
      if (!is(b, "BaseUnit")) return;
      BaseUnit bu;
      // SI exponents: small whole numbers; anything else (1e300, nan) is refused, not cast (UB).
      auto i = [&](const char* a) {
        const double x = r.real(b, a).value_or(0);
        if (!(std::fabs(x) <= 1000) || x != std::nearbyint(x))
          r.fail(b, std::string("attribute ") + a + "=\"" + attribute(b, a).value_or("") +
                        "\" is not a whole exponent between -1000 and 1000");
        return static_cast<int>(x);
      };
      bu.kg = i("kg"); bu.m = i("m"); bu.s = i("s"); bu.A = i("A"); bu.K = i("K");
      bu.mol = i("mol"); bu.cd = i("cd"); bu.rad = i("rad");
      bu.factor = r.real(b, "factor").value_or(1.0);
      bu.offset = r.real(b, "offset").value_or(0.0);
      unit.base_unit = bu;
    });
    out[unit.name] = unit;
  });
}

std::vector<ParameterValue> read_parameter_set(const R& r, const xmlNode* set, const std::string& prefix,
                                              const fs::path& base_dir) {
  if (!is(set, "ParameterSet")) r.fail(set, "expected <ssv:ParameterSet>");
  std::vector<ParameterValue> out;
  auto version = attribute(set, "version");
  if (!version || version->rfind("1.", 0) != 0) r.fail(set, "version must be 1.x");
  each_element(set, [&](xmlNode* ps) {
    if (!is(ps, "Parameters")) return;
    each_element(ps, [&](xmlNode* p) {
      if (!is(p, "Parameter")) r.fail(p, "unexpected element in Parameters");
      ParameterValue v;
      v.name = prefix + r.required(p, "name");
      v.origin = r.where(p);
      bool typed = false;
      each_element(p, [&](xmlNode* t) {
        if (auto ty = type_of(t)) {
          typed = true;
          v.type = *ty;
          v.value = r.required(t, "value");
          v.unit = attribute(t, "unit").value_or("");
          if (*ty == VarType::Real) r.real(t, "value");  // reject non-numbers here, with the line
          // A String "file:REL" names a file relative to the parameter file (so a folder of .ssd, .ssv and data
          // moves as a whole); the FMU gets the absolute path. "file:///abs" is the absolute path.
          if (*ty == VarType::String && v.value.rfind("file:", 0) == 0) {
            std::string rest = v.value.substr(v.value.rfind("file://", 0) == 0 ? 7 : 5);
            if (rest.empty()) r.fail(t, "parameter '" + v.name + "': empty file: path");
            v.value = (fs::path(rest).is_absolute() ? fs::path(rest) : fs::absolute(base_dir / rest)).lexically_normal().string();
          }
        } else if (is(t, "Binary")) {
          r.fail(t, "parameter '" + v.name + "': Binary values are not supported");
        }
      });
      if (!typed) r.fail(p, "parameter '" + v.name + "' has no value element (Real, Integer, Boolean, String)");
      out.push_back(std::move(v));
    });
  });
  return out;
}

std::vector<ParameterValue> read_bindings(const R& r, const xmlNode* list, const fs::path& base_dir,
                                          const std::string& what) {
  std::vector<ParameterValue> out;
  each_element(list, [&](xmlNode* b) {
    if (!is(b, "ParameterBinding")) r.fail(b, "unexpected element in ParameterBindings");
    auto type = attribute(b, "type").value_or("application/x-ssp-parameter-set");
    if (type != "application/x-ssp-parameter-set")
      r.fail(b, "type=\"" + type + "\": only application/x-ssp-parameter-set is supported");
    if (attribute(b, "sourceBase").value_or("SSD") != "SSD")
      r.fail(b, "sourceBase=\"component\" is not supported (give the .ssv path relative to the .ssd)");
    std::string prefix = attribute(b, "prefix").value_or("");
    each_element(b, [&](xmlNode* c) {
      if (is(c, "ParameterMapping")) r.fail(c, "ParameterMapping is not supported (name the FMU variables in the .ssv)");
    });
    std::vector<ParameterValue> got;
    if (auto src = attribute(b, "source")) {
      std::string s = *src;
      if (s.rfind("file:", 0) == 0) s = s.substr(s.rfind("file://", 0) == 0 ? 7 : 5);
      fs::path p = fs::path(s).is_absolute() ? fs::path(s) : base_dir / s;
      if (!fs::exists(p)) r.fail(b, what + ": parameter file '" + *src + "' not found (looked for " + p.string() + ")");
      got = parse_ssv(p, prefix);
    } else {
      bool inline_found = false;
      each_element(b, [&](xmlNode* c) {
        if (!is(c, "ParameterValues")) return;
        each_element(c, [&](xmlNode* set) {
          inline_found = true;
          got = read_parameter_set(r, set, prefix, base_dir);
        });
      });
      if (!inline_found) r.fail(b, "neither a source attribute nor inline ParameterValues");
    }
    out.insert(out.end(), got.begin(), got.end());
  });
  return out;
}

}  // namespace

std::vector<ParameterValue> parse_ssv(const fs::path& file, const std::string& prefix) {
  Doc d = read_xml(file);
  R r(d.file);
  return read_parameter_set(r, xmlDocGetRootElement(d.doc.get()), prefix, fs::absolute(file).parent_path());
}

SystemSpec parse_ssd(const fs::path& file) {
  if (file.extension() == ".ssp") {
    // An SSP archive (SSP 1.0 section 8): the system is SystemStructure.ssd at its root; sources and
    // bindings resolve inside it. The extracted folder lives as long as the spec (and the System).
    auto unpacked = std::make_shared<TempDir>("dieselmpc-ssp-");
    extract_archive(file, unpacked->path());
    const fs::path root = unpacked->path() / "SystemStructure.ssd";
    if (!fs::is_regular_file(root))
      throw SystemError(file.string() + ": no SystemStructure.ssd at the archive's root (SSP 1.0: the .ssp's "
                        "system structure is SystemStructure.ssd)");
    SystemSpec s = parse_ssd(root);
    s.archive = file;
    s.unpacked = std::move(unpacked);
    return s;
  }
  Doc d = read_xml(file);
  R r(d.file);
  const fs::path dir = fs::absolute(file).parent_path();
  xmlNode* root = xmlDocGetRootElement(d.doc.get());
  if (!is(root, "SystemStructureDescription")) r.fail(root, "the root element must be <ssd:SystemStructureDescription>");
  SystemSpec s;
  s.file = file;
  auto version = r.required(root, "version");
  if (version.rfind("1.", 0) != 0) r.fail(root, "version=\"" + version + "\": only SSP 1.x is supported");
  s.name = r.required(root, "name");
  const xmlNode* sys = nullptr;
  each_element(root, [&](xmlNode* e) {
    if (is(e, "System")) sys = e;
    else if (is(e, "Units")) read_units(r, e, s.units);
    else if (is(e, "DefaultExperiment")) {
      s.start_time = r.real(e, "startTime");
      s.stop_time = r.real(e, "stopTime");
      each_element(e, [&](xmlNode* an) {
        if (!is(an, "Annotations")) return;
        each_element(an, [&](xmlNode* a) {
          if (!is(a, "Annotation") || attribute(a, "type").value_or("") != "org.dieselmpc.experiment") return;
          each_element(a, [&](xmlNode* x) {
            if (is(x, "Experiment")) s.step_size = r.real(x, "stepSize");
          });
        });
      });
    }
  });
  if (!sys) r.fail(root, "missing <ssd:System>");
  s.system_name = r.required(sys, "name");
  std::set<std::string> element_names;
  each_element(sys, [&](xmlNode* e) {
    if (is(e, "Connectors")) {
      s.connectors = read_connectors(r, e);
    } else if (is(e, "ParameterBindings")) {
      s.parameters = read_bindings(r, e, dir, "system '" + s.system_name + "'");
    } else if (is(e, "Elements")) {
      each_element(e, [&](xmlNode* c) {
        if (is(c, "System")) r.fail(c, "nested systems are not supported (flatten the system into one level)");
        if (is(c, "SignalDictionaryReference")) r.fail(c, "signal dictionaries are not supported");
        if (!is(c, "Component")) r.fail(c, "unexpected element in Elements");
        SspComponent comp;
        comp.line = xmlGetLineNo(c);
        comp.name = r.required(c, "name");
        if (comp.name.empty() || comp.name.find('.') != std::string::npos)
          r.fail(c, "component name '" + comp.name + "' must be non-empty and contain no '.'");
        if (!element_names.insert(comp.name).second) r.fail(c, "component '" + comp.name + "' is declared twice");
        auto type = attribute(c, "type").value_or("application/x-fmu-sharedlibrary");
        if (type != "application/x-fmu-sharedlibrary")
          r.fail(c, "component '" + comp.name + "': type=\"" + type + "\" is not supported (only FMUs)");
        auto impl = attribute(c, "implementation").value_or("any");
        if (impl != "any" && impl != "CoSimulation")
          r.fail(c, "component '" + comp.name + "': implementation=\"" + impl + "\" (only CoSimulation is supported)");
        comp.source_text = r.required(c, "source");
        std::string src = comp.source_text;
        if (src.rfind("file:", 0) == 0) src = src.substr(src.rfind("file://", 0) == 0 ? 7 : 5);
        if (src.find("://") != std::string::npos)
          r.fail(c, "component '" + comp.name + "': source \"" + comp.source_text + "\" is not a local file");
        comp.source = fs::path(src).is_absolute() ? fs::path(src) : dir / src;
        each_element(c, [&](xmlNode* k) {
          if (is(k, "Connectors")) comp.connectors = read_connectors(r, k);
          else if (is(k, "ParameterBindings"))
            comp.parameters = read_bindings(r, k, dir, "component '" + comp.name + "'");
        });
        s.components.push_back(std::move(comp));
      });
    } else if (is(e, "Connections")) {
      each_element(e, [&](xmlNode* c) {
        if (!is(c, "Connection")) r.fail(c, "unexpected element in Connections");
        SspConnection k;
        k.line = xmlGetLineNo(c);
        k.start_element = attribute(c, "startElement").value_or("");
        k.start_connector = r.required(c, "startConnector");
        k.end_element = attribute(c, "endElement").value_or("");
        k.end_connector = r.required(c, "endConnector");
        auto sup = attribute(c, "suppressUnitConversion").value_or("false");
        k.suppress_unit_conversion = sup == "true" || sup == "1";
        each_element(c, [&](xmlNode* t) {
          if (is(t, "LinearTransformation")) {
            k.factor = r.real(t, "factor").value_or(1.0);
            k.offset = r.real(t, "offset").value_or(0.0);
          } else if (is(t, "BooleanMappingTransformation") || is(t, "IntegerMappingTransformation") ||
                     is(t, "EnumerationMappingTransformation")) {
            r.fail(t, local(t) + " is not supported (only LinearTransformation)");
          }
        });
        s.connections.push_back(std::move(k));
      });
    } else if (is(e, "SignalDictionaries")) {
      r.fail(e, "signal dictionaries are not supported");
    }
  });
  return s;
}

}  // namespace dieselmpc::master

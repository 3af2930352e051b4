#include "dieselmpc/fmu/guid.hpp"
#include "dieselmpc/text/number.hpp"

#include <cstdint>
#include <cstdio>

namespace dieselmpc::fmu {

namespace {

// Bump when the adapter's observable semantics or the state format change: old model
// descriptions then no longer match new binaries.
constexpr const char* kLayerVersion = "dieselmpc-fmi2-layer/1";

std::uint64_t fnv1a64(const std::string& s, std::uint64_t basis) {
  std::uint64_t h = basis;
  for (unsigned char c : s) {
    h ^= c;
    h *= 0x100000001b3ULL;
  }
  return h;
}

void field(std::string& out, const char* key, const std::string& value) {
  out += key;
  out += '=';
  out += std::to_string(value.size());  // length-prefixed: no ambiguity from separators
  out += ':';
  out += value;
  out += ';';
}

std::string opt(const std::optional<double>& v) { return v ? format_real(*v) : "-"; }

}  // namespace

std::string format_real(double v) { return text::general(v, 17); }

std::string canonical_interface_text(const ModelInfo& info, const Declaration& d) {
  std::string t;
  field(t, "layer", kLayerVersion);
  field(t, "modelName", info.model_name);
  field(t, "modelIdentifier", info.model_identifier);
  field(t, "description", info.description);
  field(t, "version", info.version);
  field(t, "canGetAndSetFMUstate", info.can_get_and_set_fmu_state ? "1" : "0");
  field(t, "canHandleVariableCommunicationStepSize",
        info.can_handle_variable_communication_step_size ? "1" : "0");
  for (const auto& ty : d.types()) {
    field(t, "type", ty.name);
    field(t, "quantity", ty.quantity);
    field(t, "unit", ty.unit);
    field(t, "displayUnit", ty.display_unit);
    field(t, "min", opt(ty.min));
    field(t, "max", opt(ty.max));
    field(t, "nominal", opt(ty.nominal));
  }
  for (const auto& bv : d.variables()) {
    const auto& v = bv.info;
    field(t, "var", v.name);
    field(t, "vr", std::to_string(v.value_reference));
    field(t, "type", to_string(v.type));
    field(t, "causality", to_string(v.causality));
    field(t, "variability", to_string(v.variability));
    field(t, "initial", to_string(v.initial));
    field(t, "description", v.description);
    field(t, "unit", v.unit);
    field(t, "displayUnit", v.display_unit);
    field(t, "declaredType", v.declared_type);
    field(t, "min", opt(v.min));
    field(t, "max", opt(v.max));
    field(t, "nominal", opt(v.nominal));
    if (v.has_start) {
      switch (v.type) {
        case VarType::real: field(t, "start", format_real(v.start_real)); break;
        case VarType::integer: field(t, "start", std::to_string(v.start_integer)); break;
        case VarType::boolean: field(t, "start", v.start_boolean ? "true" : "false"); break;
        case VarType::string: field(t, "start", v.start_string); break;
      }
    }
    auto deps = [&](const char* key, const std::optional<std::vector<std::string>>& list) {
      if (!list) return field(t, key, "*");
      std::string joined;
      for (const auto& n : *list) joined += n + ",";
      field(t, key, joined);
    };
    deps("dependsOn", v.depends_on);
    deps("initialDependsOn", v.initial_depends_on);
  }
  return t;
}

std::string interface_guid(const ModelInfo& info, const Declaration& d) {
  const std::string text = canonical_interface_text(info, d);
  const std::uint64_t a = fnv1a64(text, 0xcbf29ce484222325ULL);
  const std::uint64_t b = fnv1a64(text, a ^ 0x9e3779b97f4a7c15ULL);
  char buf[48];
  std::snprintf(buf, sizeof buf, "{%08x-%04x-%04x-%04x-%012llx}",
                static_cast<unsigned>(a >> 32), static_cast<unsigned>((a >> 16) & 0xffff),
                static_cast<unsigned>(a & 0xffff), static_cast<unsigned>(b >> 48),
                static_cast<unsigned long long>(b & 0xffffffffffffULL));
  return buf;
}

}  // namespace dieselmpc::fmu

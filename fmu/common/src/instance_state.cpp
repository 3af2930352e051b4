// The byte encoding of a saved FMU state (fmi2GetFMUstate / fmi2SerializeFMUstate and back): a header
// (magic, format version, header size, total size, FNV-1a checksum of the payload), then the GUID, the
// state machine's fields, every declared variable in declaration order and the unit's own hidden state.
// validate() checks the whole encoding (sizes, checksum, GUID, variable count and ranges) before restore()
// reads it back. The state machine around it is instance.cpp.
#include "instance.hpp"

#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>
#include <variant>
#include <vector>

#include "dieselmpc/fmu/state_io.hpp"

namespace dieselmpc::fmu {

namespace {

constexpr char kStateMagic[8] = {'D', 'M', 'P', 'C', 'F', 'M', 'U', 'S'};
constexpr std::uint32_t kStateFormatVersion = 1;
constexpr std::size_t kStateHeaderSize = 8 + 4 + 4 + 8 + 8;  // magic, version, header size,
                                                             // total size, payload checksum

std::uint64_t fnv1a64(const std::uint8_t* p, std::size_t n) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (std::size_t i = 0; i < n; ++i) {
    h ^= p[i];
    h *= 0x100000001b3ULL;
  }
  return h;
}

}  // namespace

std::vector<std::uint8_t> Instance::save() const {
  StateWriter w;
  w.write_string(guid_);
  w.write_u64(static_cast<std::uint64_t>(state_));
  w.write_f64(time_s_);
  w.write_f64(last_successful_time_s_);
  w.write_bool(terminate_requested_);
  w.write_bool(initial_outputs_dirty_);
  w.write_bool(feedthrough_dirty_);
  w.write_bool(experiment_.tolerance_defined);
  w.write_f64(experiment_.tolerance);
  w.write_f64(experiment_.start_time_s);
  w.write_bool(experiment_.stop_time_defined);
  w.write_f64(experiment_.stop_time_s);
  w.write_u64(decl_.variables().size());
  for (const auto& bv : decl_.variables()) {
    std::visit(
        [&](auto* p) {
          using T = std::remove_pointer_t<decltype(p)>;
          if constexpr (std::is_same_v<T, double>) w.write_f64(*p);
          else if constexpr (std::is_same_v<T, std::int32_t>) w.write_i64(*p);
          else if constexpr (std::is_same_v<T, bool>) w.write_bool(*p);
          else w.write_string(*p);
        },
        bv.ref);
  }
  StateWriter unit_state;
  unit_->save_state(unit_state);
  w.write_bytes(unit_state.bytes());

  const auto& payload = w.bytes();
  std::vector<std::uint8_t> out(kStateHeaderSize + payload.size());
  const std::uint32_t version = kStateFormatVersion;
  const std::uint32_t header = kStateHeaderSize;
  const std::uint64_t total = out.size();
  const std::uint64_t sum = fnv1a64(payload.data(), payload.size());
  std::memcpy(out.data(), kStateMagic, 8);
  std::memcpy(out.data() + 8, &version, 4);
  std::memcpy(out.data() + 12, &header, 4);
  std::memcpy(out.data() + 16, &total, 8);
  std::memcpy(out.data() + 24, &sum, 8);
  std::memcpy(out.data() + kStateHeaderSize, payload.data(), payload.size());
  return out;
}

void Instance::validate(const std::vector<std::uint8_t>& bytes) const {
  if (bytes.size() < kStateHeaderSize)
    throw StateFormatError("serialized FMU state is " + std::to_string(bytes.size()) +
                           " bytes, shorter than its " + std::to_string(kStateHeaderSize) +
                           "-byte header");
  if (std::memcmp(bytes.data(), kStateMagic, 8) != 0)
    throw StateFormatError("serialized FMU state does not start with the DMPCFMUS magic "
                           "(not a state of a dieselmpc FMU)");
  std::uint32_t version, header;
  std::uint64_t total, sum;
  std::memcpy(&version, bytes.data() + 8, 4);
  std::memcpy(&header, bytes.data() + 12, 4);
  std::memcpy(&total, bytes.data() + 16, 8);
  std::memcpy(&sum, bytes.data() + 24, 8);
  if (version != kStateFormatVersion)
    throw StateFormatError("serialized FMU state has format version " + std::to_string(version) +
                           "; this FMU reads version " + std::to_string(kStateFormatVersion));
  if (header != kStateHeaderSize)
    throw StateFormatError("serialized FMU state header size " + std::to_string(header) +
                           " is wrong");
  if (total != bytes.size())
    throw StateFormatError("serialized FMU state says it is " + std::to_string(total) +
                           " bytes but " + std::to_string(bytes.size()) + " were given");
  if (fnv1a64(bytes.data() + kStateHeaderSize, bytes.size() - kStateHeaderSize) != sum)
    throw StateFormatError("serialized FMU state checksum mismatch (corrupted data)");
  StateReader r(bytes.data() + kStateHeaderSize, bytes.size() - kStateHeaderSize);
  const std::string g = r.read_string();
  if (g != guid_)
    throw StateFormatError("serialized FMU state belongs to GUID " + g + ", this FMU is " + guid_);
  const auto s = r.read_u64();
  if (s < static_cast<std::uint64_t>(FmuState::instantiated) ||
      s > static_cast<std::uint64_t>(FmuState::terminated))
    throw StateFormatError("serialized FMU state has invalid machine state " + std::to_string(s));
  r.read_f64();
  r.read_f64();
  r.read_bool();  // terminate requested
  r.read_bool();  // initial outputs dirty
  r.read_bool();  // feedthrough dirty
  r.read_bool();  // tolerance defined
  r.read_f64();
  r.read_f64();
  r.read_bool();
  r.read_f64();
  const auto nvars = r.read_u64();
  if (nvars != decl_.variables().size())
    throw StateFormatError("serialized FMU state has " + std::to_string(nvars) +
                           " variables, this FMU declares " +
                           std::to_string(decl_.variables().size()));
  for (const auto& bv : decl_.variables()) {
    switch (bv.info.type) {
      case VarType::real: r.read_f64(); break;
      case VarType::integer: {
        const auto x = r.read_i64();
        if (x < INT32_MIN || x > INT32_MAX)
          throw StateFormatError("serialized FMU state: Integer '" + bv.info.name +
                                 "' out of 32-bit range");
        break;
      }
      case VarType::boolean: r.read_bool(); break;
      case VarType::string: r.read_string(); break;
    }
  }
  r.read_bytes();
  if (!r.at_end())
    throw StateFormatError("serialized FMU state has " + std::to_string(r.remaining()) +
                           " trailing bytes");
}

void Instance::restore(const std::vector<std::uint8_t>& bytes) {
  validate(bytes);
  StateReader r(bytes.data() + kStateHeaderSize, bytes.size() - kStateHeaderSize);
  r.read_string();
  const auto s = static_cast<FmuState>(r.read_u64());
  time_s_ = r.read_f64();
  last_successful_time_s_ = r.read_f64();
  terminate_requested_ = r.read_bool();
  initial_outputs_dirty_ = r.read_bool();
  feedthrough_dirty_ = r.read_bool();
  experiment_.tolerance_defined = r.read_bool();
  experiment_.tolerance = r.read_f64();
  experiment_.start_time_s = r.read_f64();
  experiment_.stop_time_defined = r.read_bool();
  experiment_.stop_time_s = r.read_f64();
  r.read_u64();
  for (auto& bv : decl_.variables()) {
    std::visit(
        [&](auto* p) {
          using T = std::remove_pointer_t<decltype(p)>;
          if constexpr (std::is_same_v<T, double>) *p = r.read_f64();
          else if constexpr (std::is_same_v<T, std::int32_t>) *p = static_cast<std::int32_t>(r.read_i64());
          else if constexpr (std::is_same_v<T, bool>) *p = r.read_bool();
          else *p = r.read_string();
        },
        bv.ref);
  }
  const auto unit_bytes = r.read_bytes();
  StateReader ur(unit_bytes.data(), unit_bytes.size(), "hidden state of unit " + info_.model_name);
  unit_->load_state(ur);
  if (!ur.at_end())
    throw StateFormatError("unit " + info_.model_name + ": load_state left " +
                           std::to_string(ur.remaining()) + " bytes of its saved state unread");
  state_ = s;
}

}  // namespace dieselmpc::fmu

#include "dieselmpc/nnweights/weights_file.hpp"

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <set>
#include <sstream>

#include "dieselmpc/nnweights/crc32.hpp"

namespace dieselmpc::nn {
namespace {

constexpr std::size_t kMaxHeaderBytes = 1u << 20;            // a header is a few kB; stop on garbage
constexpr std::size_t kMaxLayerSize = 1u << 20;              // keeps in * out far from overflow
constexpr std::uintmax_t kMaxFileBytes = std::uintmax_t{1} << 32;  // 1 G parameters: surely not ours

std::string fmt(const char* format, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, format, v);
  return buf;
}

bool is_token(std::string_view s) {
  if (s.empty()) return false;
  for (char c : s)
    if (static_cast<unsigned char>(c) <= ' ' || c == 0x7f) return false;
  return true;
}

std::vector<std::string_view> split_ws(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    std::size_t j = i;
    while (j < line.size() && line[j] != ' ' && line[j] != '\t') ++j;
    if (j > i) out.push_back(line.substr(i, j - i));
    i = j;
  }
  return out;
}

struct LineError {
  const std::string& source;
  std::size_t line;
  [[noreturn]] void operator()(const std::string& what) const {
    throw WeightsError(source + ": line " + std::to_string(line) + ": " + what);
  }
};

std::size_t parse_count(std::string_view t, const LineError& fail, const char* what) {
  std::size_t v = 0;
  auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  if (ec != std::errc() || p != t.data() + t.size() || v == 0)
    fail(std::string(what) + " '" + std::string(t) + "' is not a positive integer");
  return v;
}

double parse_real(std::string_view t, const LineError& fail, const std::string& what) {
  double v = 0.0;
  auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  if (ec != std::errc() || p != t.data() + t.size())
    fail(what + " '" + std::string(t) + "' is not a number");
  if (!std::isfinite(v)) fail(what + " is not finite");
  return v;
}

std::string hex32(std::uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%08x", v);
  return buf;
}

void append_le(std::string& out, const std::vector<float>& values) {
  const std::size_t at = out.size();
  out.resize(at + values.size() * 4);
  char* dst = out.data() + at;
  for (float f : values) {
    std::uint32_t u = std::bit_cast<std::uint32_t>(f);
    for (int k = 0; k < 4; ++k) *dst++ = static_cast<char>((u >> (8 * k)) & 0xFFu);
  }
}

void read_le(const char* src, std::vector<float>& values) {
  for (float& f : values) {
    std::uint32_t u = 0;
    for (int k = 0; k < 4; ++k) u |= std::uint32_t(static_cast<unsigned char>(src[k])) << (8 * k);
    f = std::bit_cast<float>(u);
    src += 4;
  }
}

}  // namespace

std::string_view to_string(Activation a) { return a == Activation::Relu ? "relu" : "linear"; }

Activation parse_activation(std::string_view text) {
  if (text == "relu") return Activation::Relu;
  if (text == "linear") return Activation::Linear;
  throw WeightsError("unknown activation '" + std::string(text) + "' (expected relu or linear)");
}

std::vector<std::size_t> NetworkWeights::layer_sizes() const {
  std::vector<std::size_t> s;
  if (layers.empty()) return s;
  s.push_back(layers.front().in);
  for (const auto& l : layers) s.push_back(l.out);
  return s;
}

std::size_t NetworkWeights::parameter_count() const {
  std::size_t n = 0;
  for (const auto& l : layers) n += l.in * l.out + l.out;
  return n;
}

bool NetworkWeights::has_input_ranges() const {
  if (inputs.empty()) return false;
  for (const auto& s : inputs)
    if (!s.has_range) return false;
  return true;
}

std::string NetworkWeights::provenance_value(std::string_view key) const {
  for (const auto& [k, v] : provenance)
    if (k == key) return v;
  return {};
}

void NetworkWeights::validate(const std::string& where) const {
  auto fail = [&](const std::string& what) { throw WeightsError(where + ": " + what); };
  if (layers.empty()) fail("the network has no layers");
  for (std::size_t l = 0; l < layers.size(); ++l) {
    const auto& L = layers[l];
    const std::string name = "layer " + std::to_string(l + 1);
    if (L.in == 0 || L.out == 0) fail(name + " has a zero size");
    if (l > 0 && L.in != layers[l - 1].out)
      fail(name + " takes " + std::to_string(L.in) + " inputs but layer " + std::to_string(l) +
           " gives " + std::to_string(layers[l - 1].out));
    if (L.weight.size() != L.in * L.out)
      fail(name + " weight has " + std::to_string(L.weight.size()) + " values, expected " +
           std::to_string(L.in * L.out));
    if (L.bias.size() != L.out)
      fail(name + " bias has " + std::to_string(L.bias.size()) + " values, expected " + std::to_string(L.out));
    for (std::size_t k = 0; k < L.weight.size(); ++k)
      if (!std::isfinite(L.weight[k]))
        fail(name + " weight[" + std::to_string(k / L.in) + "][" + std::to_string(k % L.in) + "] is not finite");
    for (std::size_t k = 0; k < L.bias.size(); ++k)
      if (!std::isfinite(L.bias[k])) fail(name + " bias[" + std::to_string(k) + "] is not finite");
  }
  auto check_signals = [&](const std::vector<Signal>& s, std::size_t expected, const char* kind) {
    if (s.size() != expected)
      fail(std::string("the network has ") + std::to_string(expected) + " " + kind + "s but " +
           std::to_string(s.size()) + " " + kind + " names are given");
    std::set<std::string> seen;
    for (const auto& sig : s) {
      if (!is_token(sig.name)) fail(std::string(kind) + " name '" + sig.name + "' is empty or has blanks");
      if (!is_token(sig.unit)) fail(std::string(kind) + " '" + sig.name + "' unit '" + sig.unit +
                                    "' is empty or has blanks (write 1 for dimensionless)");
      if (!seen.insert(sig.name).second) fail(std::string(kind) + " name '" + sig.name + "' appears twice");
      if (!std::isfinite(sig.mean)) fail(std::string(kind) + " '" + sig.name + "' mean is not finite");
      if (!std::isfinite(sig.std) || !(sig.std > 0.0))
        fail(std::string(kind) + " '" + sig.name + "' std must be finite and > 0");
      if (sig.has_range && !(std::isfinite(sig.range_min) && std::isfinite(sig.range_max) && sig.range_min <= sig.range_max))
        fail(std::string(kind) + " '" + sig.name + "' range must be finite with min <= max");
    }
  };
  check_signals(inputs, layers.front().in, "input");
  check_signals(outputs, layers.back().out, "output");
  std::size_t ranged = 0;
  for (const auto& sig : inputs) ranged += sig.has_range ? 1 : 0;
  if (ranged != 0 && ranged != inputs.size())
    fail("input_range is given for " + std::to_string(ranged) + " of the " + std::to_string(inputs.size()) +
         " inputs (all or none)");
  for (const auto& sig : outputs) {
    if (sig.has_range) fail("output '" + sig.name + "' has a range (ranges are stored for inputs only)");
    if (sig.is_lag()) fail("output '" + sig.name + "' has an input_lag (lags are of inputs only)");
  }
  for (const auto& sig : inputs) {
    if (!sig.is_lag()) continue;
    const auto src = std::find_if(inputs.begin(), inputs.end(), [&](const Signal& s) { return s.name == sig.lag_source; });
    if (src == inputs.end()) fail("input_lag '" + sig.name + "': its source '" + sig.lag_source + "' is not an input");
    if (src->is_lag()) fail("input_lag '" + sig.name + "': its source '" + sig.lag_source + "' is itself a lag");
    if (src->unit != sig.unit)
      fail("input_lag '" + sig.name + "' is in " + sig.unit + " but its source '" + src->name + "' in " + src->unit);
    if (!std::isfinite(sig.lag_tau_s) || !(sig.lag_tau_s > 0.0))
      fail("input_lag '" + sig.name + "': the time constant must be finite and > 0 s");
  }
  for (const auto& [k, v] : provenance) {
    if (!is_token(k)) fail("provenance key '" + k + "' is empty or has blanks");
    if (v.find_first_of("\r\n") != std::string::npos) fail("provenance '" + k + "' has a line break");
  }
}

NetworkWeights make_network(const std::vector<std::size_t>& sizes, Activation hidden, Activation output) {
  if (sizes.size() < 2) throw WeightsError("a network needs at least an input and an output size");
  NetworkWeights w;
  for (std::size_t l = 0; l + 1 < sizes.size(); ++l) {
    if (sizes[l] == 0 || sizes[l + 1] == 0) throw WeightsError("layer sizes must be positive");
    DenseLayer L;
    L.in = sizes[l];
    L.out = sizes[l + 1];
    L.activation = (l + 2 == sizes.size()) ? output : hidden;
    L.weight.assign(L.in * L.out, 0.0f);
    L.bias.assign(L.out, 0.0f);
    w.layers.push_back(std::move(L));
  }
  return w;
}

std::string serialize_weights(const NetworkWeights& w) {
  w.validate("serialize_weights");
  std::string payload;
  payload.reserve(w.parameter_count() * 4);
  for (const auto& L : w.layers) {
    append_le(payload, L.weight);
    append_le(payload, L.bias);
  }
  std::ostringstream h;
  h << kWeightsMagic << ' ' << kWeightsFormatVersion << '\n';
  h << "# dieselmpc EmissionsNN weights; format: docs/emissionsnn.md. Payload: per layer W (row-major\n"
       "# [out][in]) then b, little-endian float32. Normalised z = (x - mean) / std per signal.\n";
  h << "layers";
  for (auto s : w.layer_sizes()) h << ' ' << s;
  h << "\nactivations";
  for (const auto& L : w.layers) h << ' ' << to_string(L.activation);
  h << '\n';
  for (const auto& s : w.inputs)
    h << "input " << s.name << ' ' << s.unit << ' ' << fmt("%.17g", s.mean) << ' ' << fmt("%.17g", s.std) << '\n';
  for (const auto& s : w.outputs)
    h << "output " << s.name << ' ' << s.unit << ' ' << fmt("%.17g", s.mean) << ' ' << fmt("%.17g", s.std) << '\n';
  for (const auto& s : w.inputs)
    if (s.has_range) h << "input_range " << s.name << ' ' << fmt("%.17g", s.range_min) << ' ' << fmt("%.17g", s.range_max) << '\n';
  for (const auto& s : w.inputs)
    if (s.is_lag()) h << "input_lag " << s.name << ' ' << s.lag_source << ' ' << fmt("%.17g", s.lag_tau_s) << '\n';
  for (const auto& [k, v] : w.provenance) h << "provenance " << k << (v.empty() ? "" : " ") << v << '\n';
  h << "payload float32le " << payload.size() << " crc32 " << hex32(crc32(payload)) << '\n';
  h << "end_header\n";
  return h.str() + payload;
}

void write_weights(const std::filesystem::path& file, const NetworkWeights& w) {
  const std::string bytes = serialize_weights(w);
  // Write to a temporary name and rename, so a reader never sees a half-written file.
  const std::filesystem::path tmp = file.string() + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw WeightsError(file.string() + ": cannot open for writing");
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.flush();
    if (!out) throw WeightsError(file.string() + ": write failed (disk full?)");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, file, ec);
  if (ec) throw WeightsError(file.string() + ": cannot rename " + tmp.string() + ": " + ec.message());
}

NetworkWeights parse_weights(std::string_view bytes, const std::string& source) {
  std::size_t pos = 0, line_no = 0;
  auto next_line = [&](std::string_view& line) -> bool {
    if (pos >= bytes.size()) return false;
    const std::size_t nl = bytes.find('\n', pos);
    if (nl == std::string_view::npos || nl > kMaxHeaderBytes)
      throw WeightsError(source + ": line " + std::to_string(line_no + 1) +
                         ": header line not terminated within the first " + std::to_string(kMaxHeaderBytes) +
                         " bytes (not a weights file, or truncated in the header)");
    line = bytes.substr(pos, nl - pos);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    pos = nl + 1;
    ++line_no;
    return true;
  };

  std::string_view line;
  if (bytes.empty()) throw WeightsError(source + ": file is empty (expected an EmissionsNN weights file)");
  if (!next_line(line)) throw WeightsError(source + ": no header line");
  {
    auto t = split_ws(line);
    if (t.size() != 2 || t[0] != kWeightsMagic)
      throw WeightsError(source + ": line 1: not an EmissionsNN weights file (expected '" +
                         std::string(kWeightsMagic) + " " + std::to_string(kWeightsFormatVersion) + "')");
    if (t[1] != std::to_string(kWeightsFormatVersion))
      throw WeightsError(source + ": line 1: format version '" + std::string(t[1]) +
                         "' is not supported (this build reads version " +
                         std::to_string(kWeightsFormatVersion) + ")");
  }

  NetworkWeights w;
  std::vector<std::size_t> sizes;
  std::vector<Activation> acts;
  std::size_t layers_line = 0, acts_line = 0, payload_line = 0;
  std::size_t payload_bytes = 0;
  std::uint32_t payload_crc = 0;
  bool ended = false;
  while (next_line(line)) {
    const LineError fail{source, line_no};
    if (line.empty() || line.front() == '#') continue;
    auto t = split_ws(line);
    if (t.empty()) continue;
    const std::string_view key = t[0];
    if (key == "end_header") {
      ended = true;
      break;
    } else if (key == "layers") {
      if (layers_line) fail("'layers' given twice (first on line " + std::to_string(layers_line) + ")");
      layers_line = line_no;
      if (t.size() < 3) fail("'layers' needs at least an input and an output size");
      for (std::size_t k = 1; k < t.size(); ++k) {
        sizes.push_back(parse_count(t[k], fail, "layer size"));
        if (sizes.back() > kMaxLayerSize)
          fail("layer size " + std::to_string(sizes.back()) + " exceeds the limit of " + std::to_string(kMaxLayerSize));
      }
    } else if (key == "activations") {
      if (acts_line) fail("'activations' given twice (first on line " + std::to_string(acts_line) + ")");
      acts_line = line_no;
      for (std::size_t k = 1; k < t.size(); ++k) {
        try {
          acts.push_back(parse_activation(t[k]));
        } catch (const WeightsError& e) {
          fail(e.what());
        }
      }
    } else if (key == "input" || key == "output") {
      if (t.size() != 5) fail("'" + std::string(key) + "' needs: name unit mean std");
      Signal s;
      s.name = std::string(t[1]);
      s.unit = std::string(t[2]);
      s.mean = parse_real(t[3], fail, std::string(key) + " '" + s.name + "' mean");
      s.std = parse_real(t[4], fail, std::string(key) + " '" + s.name + "' std");
      if (!(s.std > 0.0)) fail(std::string(key) + " '" + s.name + "' std must be > 0");
      (key == "input" ? w.inputs : w.outputs).push_back(std::move(s));
    } else if (key == "input_range") {
      if (t.size() != 4) fail("'input_range' needs: name min max");
      const std::string name(t[1]);
      auto it = std::find_if(w.inputs.begin(), w.inputs.end(), [&](const Signal& s) { return s.name == name; });
      if (it == w.inputs.end()) fail("input_range for '" + name + "', which is not an input given above");
      if (it->has_range) fail("input_range for '" + name + "' given twice");
      it->has_range = true;
      it->range_min = parse_real(t[2], fail, "input_range '" + name + "' min");
      it->range_max = parse_real(t[3], fail, "input_range '" + name + "' max");
      if (!(it->range_min <= it->range_max)) fail("input_range '" + name + "': min above max");
    } else if (key == "input_lag") {
      if (t.size() != 4) fail("'input_lag' needs: name source time_constant_s");
      const std::string name(t[1]);
      auto it = std::find_if(w.inputs.begin(), w.inputs.end(), [&](const Signal& s) { return s.name == name; });
      if (it == w.inputs.end()) fail("input_lag for '" + name + "', which is not an input given above");
      if (it->is_lag()) fail("input_lag for '" + name + "' given twice");
      it->lag_source = std::string(t[2]);
      if (it->lag_source == name) fail("input_lag '" + name + "' names itself as its source");
      it->lag_tau_s = parse_real(t[3], fail, "input_lag '" + name + "' time constant");
      if (!(it->lag_tau_s > 0.0)) fail("input_lag '" + name + "': the time constant must be > 0 s");
    } else if (key == "provenance") {
      if (t.size() < 2) fail("'provenance' needs a key");
      const std::size_t at = t[1].data() + t[1].size() - line.data();
      std::string_view value = line.substr(at);
      while (!value.empty() && (value.front() == ' ' || value.front() == '\t')) value.remove_prefix(1);
      w.provenance.emplace_back(std::string(t[1]), std::string(value));
    } else if (key == "payload") {
      if (payload_line) fail("'payload' given twice");
      payload_line = line_no;
      if (t.size() != 5 || t[1] != "float32le" || t[3] != "crc32")
        fail("expected 'payload float32le <bytes> crc32 0x<hex>'");
      payload_bytes = parse_count(t[2], fail, "payload size");
      std::string_view hex = t[4];
      if (hex.starts_with("0x")) hex.remove_prefix(2);
      auto [p, ec] = std::from_chars(hex.data(), hex.data() + hex.size(), payload_crc, 16);
      if (ec != std::errc() || p != hex.data() + hex.size() || hex.empty() || hex.size() > 8)
        fail("payload crc32 '" + std::string(t[4]) + "' is not a 32-bit hex number");
    } else {
      fail("unknown header key '" + std::string(key) + "'");
    }
  }
  if (!ended) throw WeightsError(source + ": header has no 'end_header' line (file truncated?)");
  if (!layers_line) throw WeightsError(source + ": header has no 'layers' line");
  if (!acts_line) throw WeightsError(source + ": header has no 'activations' line");
  if (!payload_line) throw WeightsError(source + ": header has no 'payload' line");
  if (acts.size() + 1 != sizes.size())
    throw WeightsError(source + ": line " + std::to_string(acts_line) + ": " + std::to_string(acts.size()) +
                       " activations for " + std::to_string(sizes.size() - 1) + " layers");

  for (std::size_t l = 0; l + 1 < sizes.size(); ++l) {
    DenseLayer L;
    L.in = sizes[l];
    L.out = sizes[l + 1];
    L.activation = acts[l];
    w.layers.push_back(std::move(L));
  }
  if (w.parameter_count() > (kMaxFileBytes / 4))
    throw WeightsError(source + ": line " + std::to_string(layers_line) + ": " + std::to_string(w.parameter_count()) +
                       " parameters is beyond any EmissionsNN (limit " + std::to_string(kMaxFileBytes / 4) + ")");
  const std::size_t expected = w.parameter_count() * 4;
  if (payload_bytes != expected)
    throw WeightsError(source + ": line " + std::to_string(payload_line) + ": payload size " +
                       std::to_string(payload_bytes) + " bytes does not match the layers (" +
                       std::to_string(expected) + " bytes for " + std::to_string(expected / 4) + " float32)");
  const std::size_t have = bytes.size() - pos;
  if (have < payload_bytes)
    throw WeightsError(source + ": payload truncated: " + std::to_string(have) + " of " +
                       std::to_string(payload_bytes) + " bytes present");
  if (have > payload_bytes)
    throw WeightsError(source + ": " + std::to_string(have - payload_bytes) +
                       " unexpected bytes after the payload (file corrupted or concatenated)");
  const std::uint32_t crc = crc32_update(0, bytes.data() + pos, payload_bytes);
  if (crc != payload_crc)
    throw WeightsError(source + ": payload CRC-32 is " + hex32(crc) + " but the header states " +
                       hex32(payload_crc) + " (file corrupted)");
  const char* src = bytes.data() + pos;
  for (auto& L : w.layers) {
    L.weight.resize(L.in * L.out);
    L.bias.resize(L.out);
    read_le(src, L.weight);
    src += L.weight.size() * 4;
    read_le(src, L.bias);
    src += L.bias.size() * 4;
  }
  w.validate(source);
  return w;
}

NetworkWeights read_weights(const std::filesystem::path& file) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec))
    throw WeightsError(file.string() + ": no such weights file (or not a regular file)");
  const auto size = std::filesystem::file_size(file, ec);
  if (ec) throw WeightsError(file.string() + ": cannot stat: " + ec.message());
  if (size > kMaxFileBytes) throw WeightsError(file.string() + ": file too large for a weights file");
  std::ifstream in(file, std::ios::binary);
  if (!in) throw WeightsError(file.string() + ": cannot open for reading");
  std::string bytes(static_cast<std::size_t>(size), '\0');
  in.read(bytes.data(), static_cast<std::streamsize>(size));
  if (static_cast<std::uintmax_t>(in.gcount()) != size) throw WeightsError(file.string() + ": read failed");
  return parse_weights(bytes, file.string());
}

}  // namespace dieselmpc::nn

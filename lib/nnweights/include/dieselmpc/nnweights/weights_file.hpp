// The EmissionsNN weights file, format version 1 (documented in docs/emissionsnn.md).
//
// A text header (names, units, normalisation statistics, provenance: readable with `head`), then a
// binary payload of little-endian IEEE-754 float32 whose size and CRC-32 the header states:
//
//   dieselmpc-nn-weights 1
//   # comment lines start with '#'
//   layers 10 1024 512 32 2
//   activations relu relu relu linear
//   input p_rail MPa 151.25 22.5           <- name, unit, z-score mean, z-score std (one per input)
//   output NOx ppm 612.5 240.1
//   input_range p_rail 60.0 250.0          <- optional (written by `train` since issue 12): the training
//                                              data's min and max per input, physical units; all or none
//   input_lag u_egr_lag0.3s u_egr 0.3      <- optional (`train --input-lags`, issue 12): this input is another
//                                              input through a first-order lag of 0.3 s (the network's memory)
//   provenance seed 1                      <- key, then free text to the end of the line
//   payload float32le 2213384 crc32 0x1c291ca3
//   end_header
//   <payload: for each layer l = 1..L: W_l row-major [out][in] (PyTorch's weight layout), then b_l>
//
// Text header because people read and diff it; binary payload because 0.55 M parameters as text would
// be ~6 MB and need care to round-trip float32 exactly, while raw float32 is exact by construction.
// The file holds no pointers or platform-dependent sizes; every count is explicit and checked.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace dieselmpc::nn {

inline constexpr int kWeightsFormatVersion = 1;
inline constexpr std::string_view kWeightsMagic = "dieselmpc-nn-weights";

class WeightsError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

enum class Activation { Relu, Linear };
std::string_view to_string(Activation a);
// Throws WeightsError naming the text when it is not "relu" or "linear".
Activation parse_activation(std::string_view text);

// One network input or output at the model boundary: physical name and unit, and the z-score
// statistics mapping it to the network's normalised space (z = (x - mean) / std).
struct Signal {
  std::string name;
  std::string unit;
  double mean = 0.0;
  double std = 1.0;
  // The training data's range (inputs only; absent in files written before the range was stored).
  bool has_range = false;
  double range_min = 0.0, range_max = 0.0;
  // Inputs only, optional (`input_lag` lines): this input is not measured but is the input `lag_source`
  // through a first-order lag tau y' = x - y of time constant lag_tau_s, started at steady state (y = x).
  // The network then has memory: whoever evaluates it keeps the lag (emissionsnn/first_order_lag.hpp).
  std::string lag_source = {};
  double lag_tau_s = 0.0;
  bool is_lag() const { return !lag_source.empty(); }
};

struct DenseLayer {
  std::size_t in = 0;
  std::size_t out = 0;
  Activation activation = Activation::Relu;
  std::vector<float> weight;  // out * in, row-major: weight[o * in + i]
  std::vector<float> bias;    // out
};

struct NetworkWeights {
  std::vector<DenseLayer> layers;
  std::vector<Signal> inputs;
  std::vector<Signal> outputs;
  // Training provenance, in file order: ("command", "..."), ("seed", "1"), ("dataset", "..."), ...
  std::vector<std::pair<std::string, std::string>> provenance;

  std::vector<std::size_t> layer_sizes() const;  // {in_1, out_1, out_2, ..., out_L}
  std::size_t parameter_count() const;
  // Throws WeightsError naming the first inconsistency (sizes, names, non-finite numbers, std <= 0).
  void validate(const std::string& where) const;
  // True when every input carries its training range (input_range lines).
  bool has_input_ranges() const;
  // Value of a provenance key; "" if absent.
  std::string provenance_value(std::string_view key) const;
};

// Builds a network of the given sizes with every parameter zero (the trainer fills it in).
NetworkWeights make_network(const std::vector<std::size_t>& sizes, Activation hidden, Activation output);

// Serialises to the version-1 format; validate()s first.
std::string serialize_weights(const NetworkWeights& w);
void write_weights(const std::filesystem::path& file, const NetworkWeights& w);

// Parses the version-1 format. `source` names the data in error messages ("file: line N: ...").
NetworkWeights parse_weights(std::string_view bytes, const std::string& source);
NetworkWeights read_weights(const std::filesystem::path& file);

}  // namespace dieselmpc::nn

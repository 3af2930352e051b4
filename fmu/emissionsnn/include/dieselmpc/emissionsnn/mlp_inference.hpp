// Float32 inference of an EmissionsNN weights file: z-score the physical inputs, run the dense
// layers with the run-time dispatched kernel, de-normalise the outputs. Layers fed by a ReLU layer
// (float32 storage) run the sparse-input kernel on panel-packed weights: only the columns of non-zero
// inputs are read, with the row kernel's results bit for bit (dense_kernels.hpp). BFloat16 storage keeps
// the row kernels (a bfloat16 sparse-input kernel measured slower: 31 vs 23 us).
//
// Thread safety and FMU use: the (immutable) weights are shared between copies; each object owns its
// own scratch buffers, so give every FMU instance / thread its own MlpInference. No global or static
// mutable state; predict() does not allocate.
#pragma once

#include <cstddef>
#include <filesystem>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string_view>
#include <vector>

#include "dieselmpc/emissionsnn/dense_kernels.hpp"
#include "dieselmpc/nnweights/weights_file.hpp"

namespace dieselmpc::nn {

class InferenceError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

// How the layer weights are held for inference; always computed in float32. Float32 is the reference.
// Int8: per-row scales (dense_kernels.hpp, quantize_int8_rows). Reduced storages run the row kernels.
enum class WeightStorage { Float32, BFloat16, Int8 };

class MlpInference {
public:
  // Validates the weights (WeightsError) and resolves the kernel ISA (see resolve_isa()). With
  // WeightStorage::BFloat16 the weights are rounded to bfloat16 once here, with Int8 quantised per row
  // (biases stay float32).
  explicit MlpInference(NetworkWeights weights, KernelIsa isa = KernelIsa::Auto,
                        WeightStorage storage = WeightStorage::Float32);
  static MlpInference from_file(const std::filesystem::path& file, KernelIsa isa = KernelIsa::Auto);

  std::size_t input_count() const { return weights_->inputs.size(); }
  std::size_t output_count() const { return weights_->outputs.size(); }
  const std::vector<Signal>& inputs() const { return weights_->inputs; }
  const std::vector<Signal>& outputs() const { return weights_->outputs; }
  std::optional<std::size_t> input_index(std::string_view name) const;
  std::optional<std::size_t> output_index(std::string_view name) const;
  const NetworkWeights& weights() const { return *weights_; }
  KernelIsa isa() const { return isa_; }
  // The panel-packed weights of layer l (float32 storage, a layer fed by a ReLU), else null.
  const WeightBlock* packed_weights(std::size_t l) const {
    return packed_weights_ && l < packed_weights_->size() && !(*packed_weights_)[l].empty() ? &(*packed_weights_)[l]
                                                                                             : nullptr;
  }

  // Physical units in the order of inputs() / outputs(). Throws InferenceError on a size mismatch
  // or a non-finite input (naming the input); outputs are untouched then.
  void predict(std::span<const double> x, std::span<double> y);
  // The network alone, in normalised space (what the trainer's forward pass computes).
  void forward_normalized(std::span<const float> z, std::span<float> out);

private:
  const float* run_layers();

  std::shared_ptr<const NetworkWeights> weights_;
  std::shared_ptr<const std::vector<std::vector<std::uint16_t>>> bf16_weights_;  // per layer, when BFloat16
  struct Int8Layer {
    std::vector<std::int8_t> q;
    std::vector<float> scale;  // one per row
  };
  std::shared_ptr<const std::vector<Int8Layer>> int8_weights_;  // per layer, when Int8
  // Per layer: the panel-packed weights when the layer's input comes from a ReLU (float32), else empty.
  std::shared_ptr<const std::vector<WeightBlock>> packed_weights_;
  KernelIsa isa_;
  DenseKernel kernel_;
  DenseBf16Kernel bf16_kernel_;
  DenseInt8Kernel int8_kernel_;
  SparseInputKernel sparse_kernel_;
  std::vector<std::uint32_t> nonzero_scratch_;  // indices of a layer's non-zero inputs
  std::size_t widest_ = 0;
  std::vector<float> buf_a_, buf_b_;  // ping-pong activations, widest layer each
};

}  // namespace dieselmpc::nn

#include "dieselmpc/emissionsnn/mlp_inference.hpp"

#include <algorithm>
#include <cmath>
#include <string>

namespace dieselmpc::nn {

MlpInference::MlpInference(NetworkWeights weights, KernelIsa isa, WeightStorage storage)
    : isa_(resolve_isa(isa)),
      kernel_(dense_kernel(isa_)),
      bf16_kernel_(dense_bf16_kernel(isa_)),
      int8_kernel_(dense_int8_kernel(isa_)),
      sparse_kernel_(sparse_input_kernel(isa_)) {
  weights.validate("EmissionsNN weights");
  for (const auto& L : weights.layers) widest_ = std::max({widest_, L.in, L.out});
  if (storage == WeightStorage::BFloat16) {
    auto bf = std::make_shared<std::vector<std::vector<std::uint16_t>>>();
    for (const auto& L : weights.layers) {
      bf->emplace_back(L.weight.size());
      std::transform(L.weight.begin(), L.weight.end(), bf->back().begin(), to_bfloat16);
    }
    bf16_weights_ = std::move(bf);
  } else if (storage == WeightStorage::Int8) {
    auto q = std::make_shared<std::vector<Int8Layer>>();
    for (const auto& L : weights.layers) {
      q->push_back({std::vector<std::int8_t>(L.weight.size()), std::vector<float>(L.out)});
      quantize_int8_rows(L.weight.data(), L.out, L.in, q->back().q.data(), q->back().scale.data());
    }
    int8_weights_ = std::move(q);
  } else {
    // Layers fed by a ReLU get panel-packed weights for the sparse-input kernel; the others keep rows.
    auto packed = std::make_shared<std::vector<WeightBlock>>(weights.layers.size());
    for (std::size_t l = 1; l < weights.layers.size(); ++l) {
      if (weights.layers[l - 1].activation != Activation::Relu) continue;
      const auto& L = weights.layers[l];
      (*packed)[l] = WeightBlock(L.weight.size());
      pack_sparse_input_panels(L.weight.data(), L.out, L.in, (*packed)[l].data());
    }
    packed_weights_ = std::move(packed);
  }
  weights_ = std::make_shared<const NetworkWeights>(std::move(weights));
  buf_a_.assign(widest_, 0.0f);
  buf_b_.assign(widest_, 0.0f);
  nonzero_scratch_.assign(widest_, 0);
}

MlpInference MlpInference::from_file(const std::filesystem::path& file, KernelIsa isa) {
  return MlpInference(read_weights(file), isa);
}

std::optional<std::size_t> MlpInference::input_index(std::string_view name) const {
  for (std::size_t i = 0; i < weights_->inputs.size(); ++i)
    if (weights_->inputs[i].name == name) return i;
  return std::nullopt;
}

std::optional<std::size_t> MlpInference::output_index(std::string_view name) const {
  for (std::size_t i = 0; i < weights_->outputs.size(); ++i)
    if (weights_->outputs[i].name == name) return i;
  return std::nullopt;
}

// Input in buf_a_; returns the buffer holding the result (the layers ping-pong between the two).
const float* MlpInference::run_layers() {
  float* cur = buf_a_.data();
  float* nxt = buf_b_.data();
  for (std::size_t l = 0; l < weights_->layers.size(); ++l) {
    const auto& L = weights_->layers[l];
    if (packed_weights_ && !(*packed_weights_)[l].empty())
      sparse_kernel_((*packed_weights_)[l].data(), L.bias.data(), cur, nxt, L.out, L.in,
                     L.activation == Activation::Relu, nonzero_scratch_.data());
    else if (int8_weights_)
      int8_kernel_((*int8_weights_)[l].q.data(), (*int8_weights_)[l].scale.data(), L.bias.data(), cur, nxt, L.out,
                   L.in, L.activation == Activation::Relu);
    else if (bf16_weights_)
      bf16_kernel_((*bf16_weights_)[l].data(), L.bias.data(), cur, nxt, L.out, L.in, L.activation == Activation::Relu);
    else
      kernel_(L.weight.data(), L.bias.data(), cur, nxt, L.out, L.in, L.activation == Activation::Relu);
    std::swap(cur, nxt);
  }
  return cur;
}

void MlpInference::forward_normalized(std::span<const float> z, std::span<float> out) {
  if (z.size() != input_count() || out.size() != output_count())
    throw InferenceError("EmissionsNN: forward_normalized got " + std::to_string(z.size()) + " inputs and " +
                         std::to_string(out.size()) + " outputs, the network has " +
                         std::to_string(input_count()) + " and " + std::to_string(output_count()));
  std::copy(z.begin(), z.end(), buf_a_.begin());
  const float* last = run_layers();
  std::copy(last, last + output_count(), out.begin());
}

void MlpInference::predict(std::span<const double> x, std::span<double> y) {
  const auto& in = weights_->inputs;
  const auto& outs = weights_->outputs;
  if (x.size() != in.size() || y.size() != outs.size())
    throw InferenceError("EmissionsNN: predict got " + std::to_string(x.size()) + " inputs and " +
                         std::to_string(y.size()) + " outputs, the network has " + std::to_string(in.size()) +
                         " and " + std::to_string(outs.size()));
  for (std::size_t i = 0; i < in.size(); ++i) {
    if (!std::isfinite(x[i]))
      throw InferenceError("EmissionsNN: input '" + in[i].name + "' is " + (std::isnan(x[i]) ? "NaN" : "infinite"));
    buf_a_[i] = static_cast<float>((x[i] - in[i].mean) / in[i].std);
  }
  const float* last = run_layers();
  for (std::size_t o = 0; o < outs.size(); ++o) y[o] = static_cast<double>(last[o]) * outs[o].std + outs[o].mean;
}

}  // namespace dieselmpc::nn

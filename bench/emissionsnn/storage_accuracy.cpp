// Reduced-precision weight storage (bfloat16, int8 with per-row scales) against the float32 reference: the
// network on the rows of test-cell datasets (every row of each CSV given; inputs by the network's input
// names), largest and RMS difference of each output.
//   bench_emissionsnn_storage_accuracy WEIGHTS CSV...
// With --write-effective bf16|int8 OUT, writes instead a float32 weights file holding the weights that storage
// computes with (bf16 rounded; int8 dequantised, scale · q), for closed-loop runs of the EmissionsNN FMU with
// its `weights` parameter: the closed-loop effect of the storage without a storage switch in the FMU.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "dieselmpc/csv/csv_table.hpp"
#include "dieselmpc/emissionsnn/mlp_inference.hpp"

namespace nn = dieselmpc::nn;

namespace {

int write_effective(const char* storage, const char* in, const char* out) {
  nn::NetworkWeights w = nn::read_weights(in);
  for (auto& L : w.layers) {
    if (std::strcmp(storage, "bf16") == 0) {
      for (float& v : L.weight) v = nn::from_bfloat16(nn::to_bfloat16(v));
    } else if (std::strcmp(storage, "int8") == 0) {
      std::vector<std::int8_t> q(L.weight.size());
      std::vector<float> scale(L.out);
      nn::quantize_int8_rows(L.weight.data(), L.out, L.in, q.data(), scale.data());
      for (std::size_t r = 0; r < L.out; ++r)
        for (std::size_t c = 0; c < L.in; ++c) L.weight[r * L.in + c] = scale[r] * static_cast<float>(q[r * L.in + c]);
    } else {
      std::fprintf(stderr, "--write-effective: storage '%s' is not bf16 or int8\n", storage);
      return 2;
    }
  }
  nn::write_weights(out, w);
  std::printf("wrote %s: the %s storage's weights of %s as float32\n", out, storage, in);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc == 5 && std::strcmp(argv[1], "--write-effective") == 0) {
    try {
      return write_effective(argv[2], argv[3], argv[4]);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "%s\n", e.what());
      return 1;
    }
  }
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s WEIGHTS CSV...\n       %s --write-effective bf16|int8 WEIGHTS OUT\n", argv[0],
                 argv[0]);
    return 2;
  }
  try {
    nn::MlpInference f32(nn::read_weights(argv[1]), nn::KernelIsa::Auto, nn::WeightStorage::Float32);
    struct Reduced {
      const char* name;
      nn::MlpInference net;
    };
    std::vector<Reduced> reduced;
    reduced.push_back({"bf16", nn::MlpInference(nn::read_weights(argv[1]), nn::KernelIsa::Auto, nn::WeightStorage::BFloat16)});
    reduced.push_back({"int8", nn::MlpInference(nn::read_weights(argv[1]), nn::KernelIsa::Auto, nn::WeightStorage::Int8)});
    const std::size_t ni = f32.input_count(), no = f32.output_count();
    for (int a = 2; a < argc; ++a) {
      const dieselmpc::csv::Table t = dieselmpc::csv::read_csv(argv[a]);
      std::vector<const std::vector<double>*> cols;
      // A network with memory's lagged input takes its source's value (each row as a settled point): the comparison
      // is of the storage formats on the same points, not of the network's dynamics.
      for (const auto& in : f32.inputs()) cols.push_back(&t.column(in.is_lag() ? in.lag_source : in.name));
      std::vector<double> x(ni), y32(no), yr(no), lo(no, 1e300), hi(no, -1e300);
      std::vector<std::vector<double>> max_abs(reduced.size(), std::vector<double>(no, 0.0)),
          sum_sq(reduced.size(), std::vector<double>(no, 0.0));
      for (std::size_t r = 0; r < t.rows(); ++r) {
        for (std::size_t i = 0; i < ni; ++i) x[i] = (*cols[i])[r];
        f32.predict(x, y32);
        for (std::size_t o = 0; o < no; ++o) {
          lo[o] = std::min(lo[o], y32[o]);
          hi[o] = std::max(hi[o], y32[o]);
        }
        for (std::size_t k = 0; k < reduced.size(); ++k) {
          reduced[k].net.predict(x, yr);
          for (std::size_t o = 0; o < no; ++o) {
            const double d = std::abs(yr[o] - y32[o]);
            max_abs[k][o] = std::max(max_abs[k][o], d);
            sum_sq[k][o] += d * d;
          }
        }
      }
      std::printf("%s (%zu rows):\n", argv[a], t.rows());
      for (std::size_t o = 0; o < no; ++o) {
        std::printf("  %s [%s] (float32 output range %.4g .. %.4g):\n", f32.outputs()[o].name.c_str(),
                    f32.outputs()[o].unit.c_str(), lo[o], hi[o]);
        for (std::size_t k = 0; k < reduced.size(); ++k)
          std::printf("    %s: max |%s - float32| %.4g, RMS %.4g\n", reduced[k].name, reduced[k].name, max_abs[k][o],
                      std::sqrt(sum_sq[k][o] / static_cast<double>(t.rows())));
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
  return 0;
}

// bfloat16 weight storage against the float32 reference: the shipped network on the rows of the shipped
// test-cell datasets (every row of each CSV given; inputs by the network's input names), largest and RMS
// difference of the NOx and soot outputs. Usage: bench_emissionsnn_bf16_accuracy WEIGHTS CSV...
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "dieselmpc/csv/csv_table.hpp"
#include "emissionsnn/mlp_inference.hpp"

namespace nn = dieselmpc::nn;

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s WEIGHTS CSV...\n", argv[0]);
    return 2;
  }
  try {
    nn::MlpInference f32(nn::read_weights(argv[1]), nn::KernelIsa::Auto, nn::WeightStorage::Float32);
    nn::MlpInference bf16(nn::read_weights(argv[1]), nn::KernelIsa::Auto, nn::WeightStorage::BFloat16);
    const std::size_t ni = f32.input_count(), no = f32.output_count();
    for (int a = 2; a < argc; ++a) {
      const dieselmpc::csv::Table t = dieselmpc::csv::read_csv(argv[a]);
      std::vector<const std::vector<double>*> cols;
      for (const auto& in : f32.inputs()) cols.push_back(&t.column(in.name));
      std::vector<double> x(ni), y32(no), y16(no), max_abs(no, 0), sum_sq(no, 0), lo(no, 1e300), hi(no, -1e300);
      for (std::size_t r = 0; r < t.rows(); ++r) {
        for (std::size_t i = 0; i < ni; ++i) x[i] = (*cols[i])[r];
        f32.predict(x, y32);
        bf16.predict(x, y16);
        for (std::size_t o = 0; o < no; ++o) {
          const double d = std::abs(y16[o] - y32[o]);
          max_abs[o] = std::max(max_abs[o], d);
          sum_sq[o] += d * d;
          lo[o] = std::min(lo[o], y32[o]);
          hi[o] = std::max(hi[o], y32[o]);
        }
      }
      std::printf("%s (%zu rows):\n", argv[a], t.rows());
      for (std::size_t o = 0; o < no; ++o)
        std::printf("  %s [%s]: max |bf16 - float32| %.4g, RMS %.4g (float32 output range %.4g .. %.4g)\n",
                    f32.outputs()[o].name.c_str(), f32.outputs()[o].unit.c_str(), max_abs[o],
                    std::sqrt(sum_sq[o] / static_cast<double>(t.rows())), lo[o], hi[o]);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
  return 0;
}

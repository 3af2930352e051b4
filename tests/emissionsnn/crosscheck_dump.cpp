// Writes what tests/emissionsnn/crosscheck_pytorch.py needs to replay our training in PyTorch:
// the initial and final weights (our file format), the data, the batch order of every epoch, and
// the per-epoch training loss. Usage: emissionsnn_crosscheck_dump OUT_DIR
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <numeric>

#include "dieselmpc/nnweights/weights_file.hpp"
#include "dieselmpc/train/mlp_trainer.hpp"

namespace tr = dieselmpc::train;
namespace nn = dieselmpc::nn;

static void save(const tr::Mlp& net, const std::filesystem::path& p) {
  nn::NetworkWeights w;
  net.to_weights(w);
  for (Eigen::Index i = 0; i < net.W[0].cols(); ++i) w.inputs.push_back({std::string("x").append(std::to_string(i)), "1", 0.0, 1.0});
  for (Eigen::Index o = 0; o < net.W.back().rows(); ++o) w.outputs.push_back({std::string("y").append(std::to_string(o)), "1", 0.0, 1.0});
  nn::write_weights(p, w);
}

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: emissionsnn_crosscheck_dump OUT_DIR\n";
    return 2;
  }
  const std::filesystem::path out = argv[1];
  std::filesystem::create_directories(out);
  const std::size_t n = 100, epochs = 4;  // 100 = 40 + 40 + 20: the last partial batch is exercised
  tr::Rng data_rng(17, tr::RngStream::Synthetic);
  Eigen::MatrixXf X(10, n), Y(2, n);
  for (std::size_t j = 0; j < n; ++j) {
    for (int i = 0; i < 10; ++i) X(i, j) = static_cast<float>(data_rng.normal());
    Y(0, j) = std::tanh(X(0, j) + X(1, j) * X(2, j));
    Y(1, j) = 0.5f * X(3, j) - X(4, j) * X(4, j) / 3;
  }
  tr::Mlp net = tr::Mlp::zeros({10, 64, 32, 2}, nn::Activation::Relu, nn::Activation::Linear);
  tr::Rng init(5);
  tr::init_like_pytorch(net, init);
  save(net, out / "init.weights");
  tr::TrainOptions o;
  o.epochs = epochs;
  o.batch = 40;
  o.lr = 0.05f;
  o.momentum = 0.9f;
  o.lr_step = 2;
  o.lr_gamma = 0.5f;
  o.seed = 23;
  {
    std::ofstream f(out / "data.csv");
    char b[64];
    for (std::size_t j = 0; j < n; ++j) {
      for (int i = 0; i < 10; ++i) std::snprintf(b, sizeof b, "%.9g,", X(i, j)), f << b;
      std::snprintf(b, sizeof b, "%.9g,%.9g\n", Y(0, j), Y(1, j));
      f << b;
    }
  }
  {
    // The batch order train() uses: one RngStream::Shuffle stream, the previous order reshuffled.
    tr::Rng sh(o.seed, tr::RngStream::Shuffle);
    std::vector<std::size_t> order(n);
    std::iota(order.begin(), order.end(), std::size_t{0});
    std::ofstream f(out / "order.txt");
    for (std::size_t e = 0; e < epochs; ++e) {
      sh.shuffle(order);
      for (std::size_t k = 0; k < n; ++k) f << order[k] << (k + 1 < n ? ' ' : '\n');
    }
  }
  const auto h = tr::train(net, X, Y, Eigen::MatrixXf(10, 0), Eigen::MatrixXf(2, 0), o);
  {
    std::ofstream f(out / "config.txt");
    f << "batch " << o.batch << "\nlr " << o.lr << "\nmomentum " << o.momentum << "\nlr_step " << o.lr_step
      << "\nlr_gamma " << o.lr_gamma << "\n";
    for (const auto& s : h) f << "train_loss " << s.epoch << ' ' << s.train_loss << '\n';
  }
  save(net, out / "final.weights");
  return 0;
}

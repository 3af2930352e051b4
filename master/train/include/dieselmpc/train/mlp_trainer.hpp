// The trainable MLP (float32, Eigen): PyTorch-equivalent initialisation, forward pass, MSE loss,
// backpropagation, SGD with momentum and StepLR — the semantics of torch.nn.Linear, nn.ReLU,
// nn.MSELoss(reduction='mean'), optim.SGD(momentum, dampening=0, nesterov=False, weight_decay=0) and
// optim.lr_scheduler.StepLR stepped once per epoch.
//
// Layout: samples are columns (X is inputs x batch), W_l is out x in as in PyTorch.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <optional>
#include <vector>

#include "dieselmpc/nnweights/weights_file.hpp"
#include "dieselmpc/train/rng.hpp"

namespace dieselmpc::train {

using nn::Activation;

struct Mlp {
  std::vector<Eigen::MatrixXf> W;  // W[l]: out_l x in_l
  std::vector<Eigen::VectorXf> b;  // b[l]: out_l
  std::vector<Activation> act;     // act[l]

  // sizes = {in, hidden..., out}; hidden layers use `hidden`, the last layer `output`. Zero parameters.
  static Mlp zeros(const std::vector<std::size_t>& sizes, Activation hidden, Activation output);
  static Mlp from_weights(const nn::NetworkWeights& w);
  // Copies layers into `w` (sizes must match or w has no layers yet); signals and provenance untouched.
  void to_weights(nn::NetworkWeights& w) const;
  std::size_t layers() const { return W.size(); }
  std::size_t inputs() const { return W.front().cols(); }
  std::size_t outputs() const { return W.back().rows(); }
};

// nn.Linear.reset_parameters(): kaiming_uniform_(a=sqrt(5)) = U(-1/sqrt(fan_in), 1/sqrt(fan_in)) for
// the weight, the same bound for the bias; layer by layer, weight then bias. Elements are drawn in
// PyTorch's storage order (row-major [out][in]).
void init_like_pytorch(Mlp& net, Rng& rng);

// Activations kept for backpropagation.
struct Workspace {
  std::vector<Eigen::MatrixXf> A;  // pre-activations per layer
  std::vector<Eigen::MatrixXf> H;  // outputs per layer (H.back() is the prediction)
  std::vector<Eigen::MatrixXf> dA;
};

struct Gradients {
  std::vector<Eigen::MatrixXf> W;
  std::vector<Eigen::VectorXf> b;
  static Gradients like(const Mlp& net);
};

// Returns the prediction (outputs x batch), a reference into ws.
const Eigen::MatrixXf& forward(const Mlp& net, const Eigen::MatrixXf& X, Workspace& ws);
// mean((Y - T)^2) over every element; dY = d loss / dY.
float mse_loss(const Eigen::MatrixXf& Y, const Eigen::MatrixXf& T, Eigen::MatrixXf* dY = nullptr);
// Gradients of the loss whose output gradient is dY, after forward(net, X, ws).
void backward(const Mlp& net, const Eigen::MatrixXf& X, const Eigen::MatrixXf& dY, Workspace& ws, Gradients& g);
// Batched prediction in chunks (no workspace kept).
Eigen::MatrixXf predict(const Mlp& net, const Eigen::MatrixXf& X);

// SGD with momentum, PyTorch semantics: first step buf = g, then buf = momentum * buf + g; p -= lr * buf.
class SgdMomentum {
public:
  SgdMomentum(const Mlp& net, float momentum);
  void step(Mlp& net, const Gradients& g, float lr);

private:
  float momentum_;
  bool first_ = true;
  Gradients buf_;
};

// Adam, PyTorch semantics (torch.optim.Adam, amsgrad=False, weight_decay=0): m = b1 m + (1-b1) g,
// v = b2 v + (1-b2) g^2, p -= lr * (m / (1-b1^t)) / (sqrt(v / (1-b2^t)) + eps), t counted from 1.
class Adam {
public:
  Adam(const Mlp& net, float beta1, float beta2, float eps);
  void step(Mlp& net, const Gradients& g, float lr);

private:
  float beta1_, beta2_, eps_;
  long t_ = 0;
  Gradients m_, v_;
};

// StepLR: lr0 * gamma^floor(epoch / step_size), epoch counted from 0.
float step_lr(float lr0, std::size_t epoch, std::size_t step_size, float gamma);

enum class Optimizer { Sgd, Adam };
const char* to_string(Optimizer o);  // "sgd", "adam"

struct TrainOptions {
  Optimizer optimizer = Optimizer::Sgd;  // the paper's; `momentum` applies to SGD, the adam_* to Adam
  std::size_t epochs = 1000;
  std::size_t batch = 40;
  float lr = 1e-4f;
  float momentum = 0.9f;
  std::size_t lr_step = 100;
  float lr_gamma = 0.5f;
  float adam_beta1 = 0.9f, adam_beta2 = 0.999f, adam_eps = 1e-8f;  // PyTorch's defaults
  std::uint64_t seed = 1;
};

// One minibatch step, as train() and train_lagged() take it: the optimiser TrainOptions names; a non-finite batch
// loss is refused (naming the epoch), then the gradient of dY back through the workspace's forward pass of X and
// the optimiser's step at learning rate lr.
class MinibatchStep {
public:
  MinibatchStep(const Mlp& net, const TrainOptions& opts);
  void operator()(Mlp& net, const Eigen::MatrixXf& X, const Eigen::MatrixXf& dY, Workspace& ws, double batch_loss,
                  std::size_t epoch, float lr);

private:
  SgdMomentum sgd_;
  std::optional<Adam> adam_;
  Gradients g_;
};

struct EpochStats {
  std::size_t epoch = 0;  // 1-based
  float lr = 0.0f;
  double train_loss = 0.0;  // sample-weighted mean of the batch losses seen during the epoch
  double val_loss = 0.0;    // MSE on the validation split after the epoch (NaN without validation)
  double seconds = 0.0;
};

using ProgressFn = std::function<void(const EpochStats&)>;

// Trains in place. Each epoch reshuffles (stream RngStream::Shuffle of opts.seed) and keeps the last
// partial batch. Throws std::runtime_error if the loss becomes non-finite (naming the epoch).
std::vector<EpochStats> train(Mlp& net, const Eigen::MatrixXf& X, const Eigen::MatrixXf& Y,
                              const Eigen::MatrixXf& Xval, const Eigen::MatrixXf& Yval, const TrainOptions& opts,
                              const ProgressFn& progress = {});

}  // namespace dieselmpc::train

#include "dieselmpc/train/mlp_trainer.hpp"

#include "dieselmpc/train/gemm.hpp"

#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>

namespace dieselmpc::train {

using Eigen::MatrixXf;
using RowMajorMatrixXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

Mlp Mlp::zeros(const std::vector<std::size_t>& sizes, Activation hidden, Activation output) {
  if (sizes.size() < 2) throw std::invalid_argument("Mlp: need at least an input and an output size");
  Mlp net;
  for (std::size_t l = 0; l + 1 < sizes.size(); ++l) {
    if (sizes[l] == 0 || sizes[l + 1] == 0) throw std::invalid_argument("Mlp: layer sizes must be positive");
    net.W.push_back(MatrixXf::Zero(sizes[l + 1], sizes[l]));
    net.b.push_back(Eigen::VectorXf::Zero(sizes[l + 1]));
    net.act.push_back(l + 2 == sizes.size() ? output : hidden);
  }
  return net;
}

Mlp Mlp::from_weights(const nn::NetworkWeights& w) {
  Mlp net;
  for (const auto& L : w.layers) {
    net.W.push_back(Eigen::Map<const RowMajorMatrixXf>(L.weight.data(), L.out, L.in));
    net.b.push_back(Eigen::Map<const Eigen::VectorXf>(L.bias.data(), L.out));
    net.act.push_back(L.activation);
  }
  return net;
}

void Mlp::to_weights(nn::NetworkWeights& w) const {
  if (w.layers.empty()) {
    for (std::size_t l = 0; l < W.size(); ++l) {
      nn::DenseLayer L;
      L.in = W[l].cols();
      L.out = W[l].rows();
      w.layers.push_back(std::move(L));
    }
  }
  if (w.layers.size() != W.size()) throw std::invalid_argument("Mlp::to_weights: layer count differs");
  for (std::size_t l = 0; l < W.size(); ++l) {
    auto& L = w.layers[l];
    if (L.in != static_cast<std::size_t>(W[l].cols()) || L.out != static_cast<std::size_t>(W[l].rows()))
      throw std::invalid_argument("Mlp::to_weights: layer " + std::to_string(l + 1) + " size differs");
    L.activation = act[l];
    L.weight.resize(L.in * L.out);
    L.bias.resize(L.out);
    Eigen::Map<RowMajorMatrixXf>(L.weight.data(), L.out, L.in) = W[l];
    Eigen::Map<Eigen::VectorXf>(L.bias.data(), L.out) = b[l];
  }
}

void init_like_pytorch(Mlp& net, Rng& rng) {
  for (std::size_t l = 0; l < net.layers(); ++l) {
    const float bound = 1.0f / std::sqrt(static_cast<float>(net.W[l].cols()));
    for (Eigen::Index o = 0; o < net.W[l].rows(); ++o)
      for (Eigen::Index i = 0; i < net.W[l].cols(); ++i) net.W[l](o, i) = rng.uniform_float(-bound, bound);
    for (Eigen::Index o = 0; o < net.b[l].size(); ++o) net.b[l](o) = rng.uniform_float(-bound, bound);
  }
}

Gradients Gradients::like(const Mlp& net) {
  Gradients g;
  for (std::size_t l = 0; l < net.layers(); ++l) {
    g.W.push_back(MatrixXf::Zero(net.W[l].rows(), net.W[l].cols()));
    g.b.push_back(Eigen::VectorXf::Zero(net.b[l].size()));
  }
  return g;
}

const MatrixXf& forward(const Mlp& net, const MatrixXf& X, Workspace& ws) {
  const std::size_t L = net.layers();
  if (static_cast<std::size_t>(X.rows()) != net.inputs())
    throw std::invalid_argument("forward: input has " + std::to_string(X.rows()) + " rows, the network takes " +
                                std::to_string(net.inputs()));
  ws.A.resize(L);
  ws.H.resize(L);
  for (std::size_t l = 0; l < L; ++l) {
    const MatrixXf& in = (l == 0) ? X : ws.H[l - 1];
    ws.A[l].resize(net.W[l].rows(), in.cols());
    gemm(false, false, net.W[l].rows(), in.cols(), in.rows(), net.W[l].data(), net.W[l].rows(), in.data(), in.rows(),
         ws.A[l].data(), ws.A[l].rows());
    ws.A[l].colwise() += net.b[l];
    if (net.act[l] == Activation::Relu)
      ws.H[l] = ws.A[l].cwiseMax(0.0f);
    else
      ws.H[l] = ws.A[l];
  }
  return ws.H.back();
}

float mse_loss(const MatrixXf& Y, const MatrixXf& T, MatrixXf* dY) {
  if (Y.rows() != T.rows() || Y.cols() != T.cols()) throw std::invalid_argument("mse_loss: shapes differ");
  const float n = static_cast<float>(Y.size());
  const MatrixXf diff = Y - T;
  if (dY) *dY = diff * (2.0f / n);
  // Accumulate in double: the value is reported, not differentiated.
  return static_cast<float>(diff.cast<double>().squaredNorm() / static_cast<double>(Y.size()));
}

void backward(const Mlp& net, const MatrixXf& X, const MatrixXf& dY, Workspace& ws, Gradients& g) {
  const std::size_t L = net.layers();
  ws.dA.resize(L);
  // Output layer: d loss / dA = dY masked by the activation's derivative (ReLU: 1 where A > 0,
  // as torch's threshold_backward; the derivative at exactly 0 is taken as 0).
  if (net.act[L - 1] == Activation::Relu)
    ws.dA[L - 1] = (ws.A[L - 1].array() > 0.0f).select(dY.array(), 0.0f).matrix();
  else
    ws.dA[L - 1] = dY;
  for (std::size_t l = L; l-- > 0;) {
    const MatrixXf& in = (l == 0) ? X : ws.H[l - 1];
    g.W[l].resize(ws.dA[l].rows(), in.rows());
    gemm(false, true, ws.dA[l].rows(), in.rows(), in.cols(), ws.dA[l].data(), ws.dA[l].rows(), in.data(), in.rows(),
         g.W[l].data(), g.W[l].rows());
    g.b[l] = ws.dA[l].rowwise().sum();
    if (l == 0) break;
    MatrixXf dH(net.W[l].cols(), ws.dA[l].cols());
    gemm(true, false, net.W[l].cols(), ws.dA[l].cols(), net.W[l].rows(), net.W[l].data(), net.W[l].rows(),
         ws.dA[l].data(), ws.dA[l].rows(), dH.data(), dH.rows());
    if (net.act[l - 1] == Activation::Relu)
      ws.dA[l - 1] = (ws.A[l - 1].array() > 0.0f).select(dH.array(), 0.0f).matrix();
    else
      ws.dA[l - 1] = std::move(dH);
  }
}

MatrixXf predict(const Mlp& net, const MatrixXf& X) {
  MatrixXf out(net.outputs(), X.cols());
  Workspace ws;
  constexpr Eigen::Index kChunk = 2048;
  for (Eigen::Index c = 0; c < X.cols(); c += kChunk) {
    const Eigen::Index n = std::min(kChunk, X.cols() - c);
    const MatrixXf chunk = X.middleCols(c, n);
    out.middleCols(c, n) = forward(net, chunk, ws);
  }
  return out;
}

SgdMomentum::SgdMomentum(const Mlp& net, float momentum) : momentum_(momentum), buf_(Gradients::like(net)) {}

void SgdMomentum::step(Mlp& net, const Gradients& g, float lr) {
  for (std::size_t l = 0; l < net.layers(); ++l) {
    if (momentum_ == 0.0f) {
      net.W[l] -= lr * g.W[l];
      net.b[l] -= lr * g.b[l];
      continue;
    }
    if (first_) {
      buf_.W[l] = g.W[l];
      buf_.b[l] = g.b[l];
    } else {
      buf_.W[l] = momentum_ * buf_.W[l] + g.W[l];
      buf_.b[l] = momentum_ * buf_.b[l] + g.b[l];
    }
    net.W[l] -= lr * buf_.W[l];
    net.b[l] -= lr * buf_.b[l];
  }
  first_ = false;
}

Adam::Adam(const Mlp& net, float beta1, float beta2, float eps)
    : beta1_(beta1), beta2_(beta2), eps_(eps), m_(Gradients::like(net)), v_(Gradients::like(net)) {}

void Adam::step(Mlp& net, const Gradients& g, float lr) {
  ++t_;
  const float c1 = 1.0f - static_cast<float>(std::pow(static_cast<double>(beta1_), static_cast<double>(t_)));
  const float c2 = 1.0f - static_cast<float>(std::pow(static_cast<double>(beta2_), static_cast<double>(t_)));
  const float step = lr / c1, root_c2 = std::sqrt(c2);
  auto update = [&](auto& p, const auto& grad, auto& m, auto& v) {
    m = beta1_ * m + (1.0f - beta1_) * grad;
    v = beta2_ * v + (1.0f - beta2_) * grad.cwiseProduct(grad);
    // p -= lr/c1 * m / (sqrt(v)/sqrt(c2) + eps), PyTorch's order of operations
    p.array() -= step * m.array() / (v.array().sqrt() / root_c2 + eps_);
  };
  for (std::size_t l = 0; l < net.layers(); ++l) {
    update(net.W[l], g.W[l], m_.W[l], v_.W[l]);
    update(net.b[l], g.b[l], m_.b[l], v_.b[l]);
  }
}

const char* to_string(Optimizer o) { return o == Optimizer::Adam ? "adam" : "sgd"; }

float step_lr(float lr0, std::size_t epoch, std::size_t step_size, float gamma) {
  if (step_size == 0) return lr0;
  float lr = lr0;
  // Repeated multiplication, as StepLR's chainable form does in float.
  for (std::size_t k = 0; k < epoch / step_size; ++k) lr *= gamma;
  return lr;
}

MinibatchStep::MinibatchStep(const Mlp& net, const TrainOptions& opts)
    : sgd_(net, opts.optimizer == Optimizer::Sgd ? opts.momentum : 0.0f), g_(Gradients::like(net)) {
  if (opts.optimizer == Optimizer::Adam) adam_.emplace(net, opts.adam_beta1, opts.adam_beta2, opts.adam_eps);
}

void MinibatchStep::operator()(Mlp& net, const MatrixXf& X, const MatrixXf& dY, Workspace& ws, double batch_loss,
                               std::size_t epoch, float lr) {
  if (!std::isfinite(batch_loss))
    throw std::runtime_error("train: loss became " + std::to_string(batch_loss) + " in epoch " +
                             std::to_string(epoch + 1) + " (learning rate too high, or bad data)");
  backward(net, X, dY, ws, g_);
  if (adam_)
    adam_->step(net, g_, lr);
  else
    sgd_.step(net, g_, lr);
}

std::vector<EpochStats> train(Mlp& net, const MatrixXf& X, const MatrixXf& Y, const MatrixXf& Xval,
                              const MatrixXf& Yval, const TrainOptions& opts, const ProgressFn& progress) {
  const Eigen::Index n = X.cols();
  if (n == 0) throw std::invalid_argument("train: the training set is empty");
  if (Y.cols() != n) throw std::invalid_argument("train: inputs and targets have different sample counts");
  if (static_cast<std::size_t>(X.rows()) != net.inputs() || static_cast<std::size_t>(Y.rows()) != net.outputs())
    throw std::invalid_argument("train: data dimensions do not match the network");
  if (opts.batch == 0) throw std::invalid_argument("train: batch size must be positive");

  Rng shuffle_rng(opts.seed, RngStream::Shuffle);
  MinibatchStep minibatch_step(net, opts);
  Workspace ws;
  MatrixXf xb, yb, dY;
  std::vector<std::size_t> order(static_cast<std::size_t>(n));
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::vector<EpochStats> history;
  history.reserve(opts.epochs);

  for (std::size_t epoch = 0; epoch < opts.epochs; ++epoch) {
    const auto t0 = std::chrono::steady_clock::now();
    const float lr = step_lr(opts.lr, epoch, opts.lr_step, opts.lr_gamma);
    shuffle_rng.shuffle(order);
    double loss_sum = 0.0;
    for (std::size_t start = 0; start < order.size(); start += opts.batch) {
      const std::size_t m = std::min(opts.batch, order.size() - start);
      xb.resize(X.rows(), static_cast<Eigen::Index>(m));
      yb.resize(Y.rows(), static_cast<Eigen::Index>(m));
      for (std::size_t k = 0; k < m; ++k) {
        xb.col(k) = X.col(static_cast<Eigen::Index>(order[start + k]));
        yb.col(k) = Y.col(static_cast<Eigen::Index>(order[start + k]));
      }
      const MatrixXf& pred = forward(net, xb, ws);
      const float loss = mse_loss(pred, yb, &dY);
      minibatch_step(net, xb, dY, ws, loss, epoch, lr);
      loss_sum += static_cast<double>(loss) * static_cast<double>(m);
    }
    EpochStats s;
    s.epoch = epoch + 1;
    s.lr = lr;
    s.train_loss = loss_sum / static_cast<double>(order.size());
    s.val_loss = Xval.cols() > 0 ? mse_loss(predict(net, Xval), Yval) : std::numeric_limits<double>::quiet_NaN();
    s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    history.push_back(s);
    if (progress) progress(s);
  }
  return history;
}

}  // namespace dieselmpc::train

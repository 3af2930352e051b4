// Backpropagation against finite differences; initialisation, MSE, SGD-momentum and StepLR semantics
// against hand-computed values (PyTorch's documented definitions); a short training run; the trainer's
// forward pass against the inference library.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "dieselmpc/emissionsnn/mlp_inference.hpp"
#include "dieselmpc/train/mlp_trainer.hpp"

namespace tr = dieselmpc::train;
namespace nn = dieselmpc::nn;
using Eigen::MatrixXf;

namespace {

double loss_of(const tr::Mlp& net, const MatrixXf& X, const MatrixXf& T) {
  tr::Workspace ws;
  const MatrixXf& Y = tr::forward(net, X, ws);
  return static_cast<double>(tr::mse_loss(Y, T));
}

MatrixXf random_matrix(Eigen::Index r, Eigen::Index c, tr::Rng& rng, float a = 1.0f) {
  MatrixXf m(r, c);
  for (Eigen::Index j = 0; j < c; ++j)
    for (Eigen::Index i = 0; i < r; ++i) m(i, j) = rng.uniform_float(-a, a);
  return m;
}

void gradient_check(nn::Activation out_act) {
  tr::Rng rng(5, tr::RngStream::Synthetic);
  tr::Mlp net = tr::Mlp::zeros({4, 7, 5, 3}, nn::Activation::Relu, out_act);
  tr::Rng init(11);
  tr::init_like_pytorch(net, init);
  // Shift output biases so that a ReLU output layer has active units.
  if (out_act == nn::Activation::Relu) net.b.back().array() += 0.6f;
  const MatrixXf X = random_matrix(4, 6, rng, 2.0f), T = random_matrix(3, 6, rng);
  tr::Workspace ws;
  MatrixXf dY;
  tr::mse_loss(tr::forward(net, X, ws), T, &dY);
  // Precondition: no pre-activation near a ReLU kink, where the loss is not differentiable.
  float closest = 1e9f;
  for (const auto& A : ws.A) closest = std::min(closest, A.cwiseAbs().minCoeff());
  ASSERT_GT(closest, 2e-3f) << "choose another seed: a pre-activation sits on a kink";
  tr::Gradients g = tr::Gradients::like(net);
  tr::backward(net, X, dY, ws, g);

  const float h = 1e-3f;
  double max_err = 0.0;
  int checked = 0;
  auto check = [&](float& p, float analytic) {
    const float p0 = p;
    p = p0 + h;
    const double lp = loss_of(net, X, T);
    p = p0 - h;
    const double lm = loss_of(net, X, T);
    p = p0;
    const double numeric = (lp - lm) / (2.0 * h);
    const double err = std::abs(numeric - analytic) / std::max(1e-2, std::abs(numeric) + std::abs(analytic));
    max_err = std::max(max_err, err);
    EXPECT_LT(err, 2e-2) << "numeric " << numeric << " analytic " << analytic;
    ++checked;
  };
  for (std::size_t l = 0; l < net.layers(); ++l) {
    for (Eigen::Index i = 0; i < net.W[l].size(); ++i) check(net.W[l].data()[i], g.W[l].data()[i]);
    for (Eigen::Index i = 0; i < net.b[l].size(); ++i) check(net.b[l].data()[i], g.b[l].data()[i]);
  }
  EXPECT_EQ(checked, 4 * 7 + 7 + 7 * 5 + 5 + 5 * 3 + 3);
  // And the gradient is not trivially zero.
  EXPECT_GT(g.W[0].cwiseAbs().maxCoeff(), 1e-3f);
}

}  // namespace

TEST(Backprop, FiniteDifferencesLinearOutput) { gradient_check(nn::Activation::Linear); }
TEST(Backprop, FiniteDifferencesReluOutput) { gradient_check(nn::Activation::Relu); }

TEST(Loss, MseIsTheMeanOverOutputsAndBatch) {
  MatrixXf Y(2, 3), T(2, 3), dY;
  Y << 1, 2, 3, 4, 5, 6;
  T << 0, 2, 5, 4, 2, 6;
  // errors 1, 0, -2, 0, 3, 0 -> squares sum 14 over 6 elements.
  EXPECT_FLOAT_EQ(tr::mse_loss(Y, T, &dY), 14.0f / 6.0f);
  MatrixXf expect(2, 3);
  expect << 2.0f / 6, 0, -4.0f / 6, 0, 6.0f / 6, 0;
  EXPECT_TRUE(dY.isApprox(expect));
}

TEST(Init, BoundsOrderAndMomentsOfPyTorchLinear) {
  tr::Mlp net = tr::Mlp::zeros({10, 1024, 512, 32, 2}, nn::Activation::Relu, nn::Activation::Linear);
  tr::Rng rng(1);
  tr::init_like_pytorch(net, rng);
  const int fan_in[] = {10, 1024, 512, 32};
  for (std::size_t l = 0; l < 4; ++l) {
    const float bound = 1.0f / std::sqrt(static_cast<float>(fan_in[l]));
    EXPECT_LE(net.W[l].cwiseAbs().maxCoeff(), bound);
    EXPECT_LE(net.b[l].cwiseAbs().maxCoeff(), bound);
    // Spread: the largest |w| reaches close to the bound (not e.g. a normal or a smaller range).
    EXPECT_GT(net.W[l].cwiseAbs().maxCoeff(), 0.9f * bound);
  }
  // Layer 2 (524288 weights): U(-b, b) has variance b^2/3 = 1/(3*1024).
  const double var = net.W[1].cast<double>().squaredNorm() / net.W[1].size();
  EXPECT_NEAR(var * 3 * 1024, 1.0, 0.01);
  EXPECT_NEAR(net.W[1].cast<double>().mean(), 0.0, 1e-3 / std::sqrt(1024.0) * 3);
  // Order of draws: layer 1 weight in PyTorch storage order (row-major [out][in]), then its bias.
  tr::Rng again(1);
  const float b1 = 1.0f / std::sqrt(10.0f);
  EXPECT_EQ(net.W[0](0, 0), again.uniform_float(-b1, b1));
  EXPECT_EQ(net.W[0](0, 1), again.uniform_float(-b1, b1));
  for (int k = 2; k < 10 * 1024; ++k) again.uniform_float(-b1, b1);
  EXPECT_EQ(net.b[0](0), again.uniform_float(-b1, b1));
}

TEST(Sgd, MomentumSemanticsHandComputed) {
  // One linear unit y = w x + b, x = 2, target 1, w = 0.5, b = 0.1, lr 0.1, momentum 0.9.
  tr::Mlp net = tr::Mlp::zeros({1, 1}, nn::Activation::Relu, nn::Activation::Linear);
  net.W[0](0, 0) = 0.5f;
  net.b[0](0) = 0.1f;
  MatrixXf X(1, 1), T(1, 1), dY;
  X << 2.0f;
  T << 1.0f;
  tr::SgdMomentum opt(net, 0.9f);
  tr::Workspace ws;
  tr::Gradients g = tr::Gradients::like(net);
  auto step = [&] {
    tr::mse_loss(tr::forward(net, X, ws), T, &dY);
    tr::backward(net, X, dY, ws, g);
    opt.step(net, g, 0.1f);
  };
  // Step 1: y = 1.1, dL/dy = 0.2, g_w = 0.4, g_b = 0.2; buffer = g (no momentum on the first step):
  // w = 0.5 - 0.04 = 0.46, b = 0.1 - 0.02 = 0.08.
  step();
  EXPECT_NEAR(g.W[0](0, 0), 0.4f, 1e-7);
  EXPECT_NEAR(net.W[0](0, 0), 0.46f, 1e-7);
  EXPECT_NEAR(net.b[0](0), 0.08f, 1e-7);
  // Step 2: y = 0.92 + 0.08 = 1.0, g = 0; buffer = 0.9 * 0.4 = 0.36 and 0.9 * 0.2 = 0.18:
  // w = 0.46 - 0.036 = 0.424, b = 0.08 - 0.018 = 0.062.
  step();
  EXPECT_NEAR(g.W[0](0, 0), 0.0f, 1e-6);
  EXPECT_NEAR(net.W[0](0, 0), 0.424f, 1e-6);
  EXPECT_NEAR(net.b[0](0), 0.062f, 1e-6);
  // Step 3: y = 0.848 + 0.062 = 0.91, dL/dy = -0.18, g_w = -0.36, g_b = -0.18;
  // buffer_w = 0.9 * 0.36 - 0.36 = -0.036 -> w = 0.424 + 0.0036 = 0.4276;
  // buffer_b = 0.9 * 0.18 - 0.18 = -0.018 -> b = 0.062 + 0.0018 = 0.0638.
  step();
  EXPECT_NEAR(net.W[0](0, 0), 0.4276f, 1e-6);
  EXPECT_NEAR(net.b[0](0), 0.0638f, 1e-6);
}

TEST(Adam, EqualsTheTextbookAlgorithmInDouble) {
  // The same linear unit as above, trained by Adam against Kingma & Ba's Algorithm 1 written out here in
  // double (m, v, bias-corrected m^ and v^, theta -= alpha m^ / (sqrt(v^) + eps)), which is also what
  // torch.optim.Adam computes (its eps is added to sqrt(v)/sqrt(1 - b2^t), the same quantity).
  tr::Mlp net = tr::Mlp::zeros({1, 1}, nn::Activation::Relu, nn::Activation::Linear);
  net.W[0](0, 0) = 0.5f;
  net.b[0](0) = 0.1f;
  MatrixXf X(1, 1), T(1, 1), dY;
  X << 2.0f;
  T << 1.0f;
  const double lr = 0.01, b1 = 0.9, b2 = 0.999, eps = 1e-8;
  tr::Adam opt(net, static_cast<float>(b1), static_cast<float>(b2), static_cast<float>(eps));
  tr::Workspace ws;
  tr::Gradients g = tr::Gradients::like(net);
  double w = 0.5, b = 0.1, mw = 0, mb = 0, vw = 0, vb = 0;
  for (int t = 1; t <= 20; ++t) {
    tr::mse_loss(tr::forward(net, X, ws), T, &dY);
    tr::backward(net, X, dY, ws, g);
    opt.step(net, g, static_cast<float>(lr));
    // Reference: loss (w x + b - 1)^2, d/dw = 2 (w x + b - 1) x, d/db = 2 (w x + b - 1).
    const double r = w * 2.0 + b - 1.0, gw = 2 * r * 2.0, gb = 2 * r;
    mw = b1 * mw + (1 - b1) * gw, mb = b1 * mb + (1 - b1) * gb;
    vw = b2 * vw + (1 - b2) * gw * gw, vb = b2 * vb + (1 - b2) * gb * gb;
    const double c1 = 1 - std::pow(b1, t), c2 = 1 - std::pow(b2, t);
    w -= lr * (mw / c1) / (std::sqrt(vw / c2) + eps);
    b -= lr * (mb / c1) / (std::sqrt(vb / c2) + eps);
    EXPECT_NEAR(net.W[0](0, 0), w, 2e-6) << "step " << t;
    EXPECT_NEAR(net.b[0](0), b, 2e-6) << "step " << t;
  }
  // The first step moves each parameter by lr against its gradient's sign, whatever its size.
  tr::Mlp fresh = tr::Mlp::zeros({1, 1}, nn::Activation::Relu, nn::Activation::Linear);
  tr::Adam first(fresh, 0.9f, 0.999f, 1e-8f);
  tr::Gradients big = tr::Gradients::like(fresh);
  big.W[0](0, 0) = 1234.0f;
  big.b[0](0) = -0.001f;
  first.step(fresh, big, 0.01f);
  EXPECT_NEAR(fresh.W[0](0, 0), -0.01f, 1e-7);
  EXPECT_NEAR(fresh.b[0](0), 0.01f, 1e-6);
}

TEST(Train, AdamLowersValidationLossOnASmoothFunction) {
  tr::Rng rng(21, tr::RngStream::Synthetic);
  MatrixXf X = random_matrix(3, 1500, rng, 1.5f), Xv = random_matrix(3, 300, rng, 1.5f), Y(2, 1500), Yv(2, 300);
  auto f = [](const MatrixXf& x, MatrixXf& y) {
    for (Eigen::Index i = 0; i < x.cols(); ++i) {
      y(0, i) = std::sin(x(0, i)) + 0.5f * x(1, i) * x(1, i) - 0.3f * x(2, i);
      y(1, i) = x(0, i) * x(1, i) + 0.2f;
    }
  };
  f(X, Y);
  f(Xv, Yv);
  tr::Mlp net = tr::Mlp::zeros({3, 64, 32, 2}, nn::Activation::Relu, nn::Activation::Linear);
  tr::Rng init(4);
  tr::init_like_pytorch(net, init);
  const double before = tr::mse_loss(tr::predict(net, Xv), Yv);
  tr::TrainOptions o;
  o.optimizer = tr::Optimizer::Adam;
  o.epochs = 40;
  o.lr = 1e-3f;
  o.lr_step = 20;
  const auto h = tr::train(net, X, Y, Xv, Yv, o);
  EXPECT_LT(h.back().val_loss, 0.1 * before) << "before " << before << " after " << h.back().val_loss;
  EXPECT_LT(h.back().val_loss, 0.05);
  EXPECT_STREQ(tr::to_string(o.optimizer), "adam");
}

TEST(StepLr, HalvesEveryStepSizeEpochs) {
  EXPECT_FLOAT_EQ(tr::step_lr(1e-4f, 0, 100, 0.5f), 1e-4f);
  EXPECT_FLOAT_EQ(tr::step_lr(1e-4f, 99, 100, 0.5f), 1e-4f);
  EXPECT_FLOAT_EQ(tr::step_lr(1e-4f, 100, 100, 0.5f), 5e-5f);
  EXPECT_FLOAT_EQ(tr::step_lr(1e-4f, 250, 100, 0.5f), 2.5e-5f);
  EXPECT_FLOAT_EQ(tr::step_lr(1e-4f, 999, 100, 0.5f), 1e-4f / 512);
}

TEST(Train, EpochLearningRatesFollowStepLr) {
  tr::Mlp net = tr::Mlp::zeros({1, 1}, nn::Activation::Relu, nn::Activation::Linear);
  MatrixXf X = MatrixXf::Ones(1, 4), Y = MatrixXf::Zero(1, 4);
  tr::TrainOptions o;
  o.epochs = 7;
  o.batch = 2;
  o.lr = 0.01f;
  o.lr_step = 3;
  const auto h = tr::train(net, X, Y, MatrixXf(1, 0), MatrixXf(1, 0), o);
  ASSERT_EQ(h.size(), 7u);
  const float expect[] = {0.01f, 0.01f, 0.01f, 0.005f, 0.005f, 0.005f, 0.0025f};
  for (int e = 0; e < 7; ++e) EXPECT_FLOAT_EQ(h[e].lr, expect[e]) << e;
  EXPECT_TRUE(std::isnan(h[0].val_loss));
}

TEST(Train, LastPartialBatchIsKept) {
  // Five identical samples (x = 1, y = 0), batch 2, no momentum: with s = w + b each step does
  // s <- s - lr * (dL/dw + dL/db) = s (1 - 4 lr) whatever the batch size. Three steps per epoch
  // (2 + 2 + 1) if the last partial batch is kept, two if it were dropped.
  tr::Mlp net = tr::Mlp::zeros({1, 1}, nn::Activation::Relu, nn::Activation::Linear);
  net.W[0](0, 0) = 0.3f;
  net.b[0](0) = 0.2f;
  MatrixXf X = MatrixXf::Ones(1, 5), Y = MatrixXf::Zero(1, 5);
  tr::TrainOptions o;
  o.epochs = 1;
  o.batch = 2;
  o.lr = 0.05f;
  o.momentum = 0.0f;
  tr::train(net, X, Y, MatrixXf(1, 0), MatrixXf(1, 0), o);
  EXPECT_NEAR(net.W[0](0, 0) + net.b[0](0), 0.5 * std::pow(0.8, 3), 1e-6);
}

TEST(Train, ShortRunOnASmoothFunctionLowersValidationLoss) {
  // y1 = sin(x1) + 0.5 x2^2 - 0.3 x3, y2 = x1 x2 + 0.2: standardised-ish targets on x ~ U(-1.5, 1.5)^3.
  tr::Rng rng(21, tr::RngStream::Synthetic);
  auto make = [&](int n, MatrixXf& X, MatrixXf& Y) {
    X = random_matrix(3, n, rng, 1.5f);
    Y.resize(2, n);
    for (int i = 0; i < n; ++i) {
      Y(0, i) = std::sin(X(0, i)) + 0.5f * X(1, i) * X(1, i) - 0.3f * X(2, i);
      Y(1, i) = X(0, i) * X(1, i) + 0.2f;
    }
  };
  MatrixXf X, Y, Xv, Yv;
  make(1500, X, Y);
  make(300, Xv, Yv);
  tr::Mlp net = tr::Mlp::zeros({3, 64, 32, 2}, nn::Activation::Relu, nn::Activation::Linear);
  tr::Rng init(4);
  tr::init_like_pytorch(net, init);
  const double before = tr::mse_loss(tr::predict(net, Xv), Yv);
  tr::TrainOptions o;
  o.epochs = 40;
  o.batch = 40;
  o.lr = 0.02f;
  o.lr_step = 20;
  const auto h = tr::train(net, X, Y, Xv, Yv, o);
  const double after = h.back().val_loss;
  EXPECT_LT(after, 0.1 * before) << "before " << before << " after " << after;
  EXPECT_LT(after, 0.05);  // target variance is ~0.6; a fit explains > 90 %
  EXPECT_LT(h.back().train_loss, h.front().train_loss);
}

TEST(Train, SameSeedSameWeightsBitwise) {
  auto run = [](std::uint64_t seed) {
    tr::Rng rng(2, tr::RngStream::Synthetic);
    MatrixXf X = random_matrix(3, 200, rng), Y = random_matrix(2, 200, rng);
    tr::Mlp net = tr::Mlp::zeros({3, 16, 2}, nn::Activation::Relu, nn::Activation::Linear);
    tr::Rng init(seed);
    tr::init_like_pytorch(net, init);
    tr::TrainOptions o;
    o.epochs = 3;
    o.lr = 0.01f;
    o.seed = seed;
    tr::train(net, X, Y, MatrixXf(3, 0), MatrixXf(2, 0), o);
    return net;
  };
  const tr::Mlp a = run(8), b = run(8), c = run(9);
  EXPECT_TRUE((a.W[0].array() == b.W[0].array()).all());
  EXPECT_TRUE((a.W[1].array() == b.W[1].array()).all());
  EXPECT_FALSE((a.W[0].array() == c.W[0].array()).all());
}

TEST(Train, DivergenceIsReportedWithTheEpoch) {
  tr::Rng rng(2, tr::RngStream::Synthetic);
  MatrixXf X = random_matrix(3, 100, rng, 1e3f), Y = random_matrix(2, 100, rng, 1e3f);
  tr::Mlp net = tr::Mlp::zeros({3, 16, 2}, nn::Activation::Relu, nn::Activation::Linear);
  tr::Rng init(1);
  tr::init_like_pytorch(net, init);
  tr::TrainOptions o;
  o.epochs = 50;
  o.lr = 10.0f;
  try {
    tr::train(net, X, Y, MatrixXf(3, 0), MatrixXf(2, 0), o);
    FAIL() << "no divergence detected";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("in epoch"), std::string::npos) << e.what();
  }
}

TEST(Inference, EqualsTheTrainersForwardPass) {
  tr::Mlp net = tr::Mlp::zeros({10, 1024, 512, 32, 2}, nn::Activation::Relu, nn::Activation::Linear);
  tr::Rng init(3);
  tr::init_like_pytorch(net, init);
  nn::NetworkWeights w;
  net.to_weights(w);
  for (int i = 0; i < 10; ++i) w.inputs.push_back({std::string("x").append(std::to_string(i)), "1", 0.0, 1.0});
  w.outputs = {{"NOx", "ppm", 0.0, 1.0}, {"soot", "%", 0.0, 1.0}};
  // Through the file format too, as the FMU will load it.
  const nn::NetworkWeights loaded = nn::parse_weights(nn::serialize_weights(w), "mem");
  EXPECT_TRUE(tr::Mlp::from_weights(loaded).W[1].isApprox(net.W[1], 0.0f));
  tr::Rng rng(6, tr::RngStream::Synthetic);
  const MatrixXf X = random_matrix(10, 64, rng, 2.0f);
  const MatrixXf Y = tr::predict(net, X);
  for (auto isa : {nn::KernelIsa::Generic, nn::KernelIsa::Auto}) {
    nn::MlpInference inf(loaded, isa);
    float out[2];
    for (Eigen::Index j = 0; j < X.cols(); ++j) {
      std::vector<float> z(X.col(j).data(), X.col(j).data() + 10);
      inf.forward_normalized(z, out);
      for (int o = 0; o < 2; ++o)
        ASSERT_NEAR(out[o], Y(o, j), 2e-5f * (1.0f + std::abs(Y(o, j)))) << "sample " << j << " isa " << nn::to_string(isa);
    }
  }
}

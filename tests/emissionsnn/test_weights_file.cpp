// Weights file format v1: exact round trip, and a clear error for every way a file can be wrong.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <unistd.h>

#include "dieselmpc/nnweights/crc32.hpp"
#include "dieselmpc/nnweights/weights_file.hpp"

namespace nn = dieselmpc::nn;

namespace {

nn::NetworkWeights small_net() {
  nn::NetworkWeights w = nn::make_network({3, 4, 2}, nn::Activation::Relu, nn::Activation::Linear);
  float v = -1.0f;
  for (auto& L : w.layers) {
    for (auto& x : L.weight) x = (v += 0.137f);
    for (auto& x : L.bias) x = (v -= 0.071f);
  }
  w.layers[0].weight[5] = 1e-38f;  // a subnormal-adjacent value must survive exactly
  w.inputs = {{"p_im", "kPa", 150.25, 30.5}, {"N_e", "rpm", 1500.0, 400.0}, {"u_egr", "%", 20.0, 10.0}};
  w.outputs = {{"NOx", "ppm", 600.0, 250.0}, {"soot", "%", 5.0, 3.0}};
  w.provenance = {{"command", "dieselmpc train --seed 3 --out x"}, {"seed", "3"}};
  return w;
}

std::string expect_error(const std::string& bytes) {
  try {
    nn::parse_weights(bytes, "net.weights");
  } catch (const nn::WeightsError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no error";
  return {};
}

std::size_t payload_start(const std::string& bytes) { return bytes.find("end_header\n") + 11; }

// Replaces the crc32 in the header with the CRC of the (modified) payload.
std::string refresh_crc(std::string bytes) {
  const std::size_t p = payload_start(bytes);
  const std::uint32_t c = nn::crc32(std::string_view(bytes).substr(p));
  char hex[16];
  std::snprintf(hex, sizeof hex, "0x%08x", c);
  const std::size_t at = bytes.find("crc32 0x") + 6;
  bytes.replace(at, 10, hex);
  return bytes;
}

}  // namespace

TEST(Crc32, StandardCheckValue) {
  // The catalogued check value of CRC-32/ISO-HDLC (zlib, PNG) for "123456789".
  EXPECT_EQ(nn::crc32("123456789"), 0xCBF43926u);
  EXPECT_EQ(nn::crc32(""), 0u);
  EXPECT_EQ(nn::crc32_update(nn::crc32("1234"), "56789", 5), 0xCBF43926u);
}

TEST(WeightsFile, RoundTripIsBitExact) {
  const nn::NetworkWeights w = small_net();
  const std::string bytes = nn::serialize_weights(w);
  EXPECT_EQ(bytes.rfind("dieselmpc-nn-weights 1\n", 0), 0u);
  EXPECT_NE(bytes.find("layers 3 4 2\n"), std::string::npos);
  EXPECT_NE(bytes.find("activations relu linear\n"), std::string::npos);
  EXPECT_EQ(bytes.size() - payload_start(bytes), w.parameter_count() * 4);
  const nn::NetworkWeights r = nn::parse_weights(bytes, "mem");
  ASSERT_EQ(r.layers.size(), 2u);
  for (std::size_t l = 0; l < 2; ++l) {
    EXPECT_EQ(r.layers[l].activation, w.layers[l].activation);
    ASSERT_EQ(r.layers[l].weight.size(), w.layers[l].weight.size());
    EXPECT_EQ(std::memcmp(r.layers[l].weight.data(), w.layers[l].weight.data(), w.layers[l].weight.size() * 4), 0);
    EXPECT_EQ(std::memcmp(r.layers[l].bias.data(), w.layers[l].bias.data(), w.layers[l].bias.size() * 4), 0);
  }
  ASSERT_EQ(r.inputs.size(), 3u);
  EXPECT_EQ(r.inputs[2].name, "u_egr");
  EXPECT_EQ(r.inputs[2].unit, "%");
  EXPECT_EQ(r.inputs[0].mean, 150.25);
  EXPECT_EQ(r.outputs[1].std, 3.0);
  EXPECT_EQ(r.provenance_value("command"), "dieselmpc train --seed 3 --out x");
  EXPECT_EQ(r.provenance_value("seed"), "3");
  EXPECT_EQ(nn::serialize_weights(r), bytes);
}

TEST(WeightsFile, PayloadIsLittleEndianRowMajor) {
  nn::NetworkWeights w = nn::make_network({2, 1}, nn::Activation::Relu, nn::Activation::Linear);
  w.layers[0].weight = {1.0f, -2.0f};
  w.layers[0].bias = {0.5f};
  w.inputs = {{"a", "1", 0, 1}, {"b", "1", 0, 1}};
  w.outputs = {{"y", "1", 0, 1}};
  const std::string bytes = nn::serialize_weights(w);
  const std::string payload = bytes.substr(payload_start(bytes));
  // IEEE-754 float32: 1.0 = 0x3F800000, -2.0 = 0xC0000000, 0.5 = 0x3F000000, least significant byte first.
  const std::string expected("\x00\x00\x80\x3f\x00\x00\x00\xc0\x00\x00\x00\x3f", 12);
  EXPECT_EQ(payload, expected);
}

TEST(WeightsFile, FileRoundTripAndMissingFile) {
  const auto path = std::filesystem::temp_directory_path() / ("nn_rt_" + std::to_string(::getpid()) + ".weights");
  nn::write_weights(path, small_net());
  EXPECT_EQ(nn::read_weights(path).parameter_count(), small_net().parameter_count());
  std::filesystem::remove(path);
  try {
    nn::read_weights(path);
    FAIL() << "no error";
  } catch (const nn::WeightsError& e) {
    EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("no such weights file"), std::string::npos);
  }
}

TEST(WeightsFile, TruncatedPayloadNamesTheSizes) {
  const std::string bytes = nn::serialize_weights(small_net());
  const std::string msg = expect_error(bytes.substr(0, bytes.size() - 7));
  EXPECT_NE(msg.find("net.weights"), std::string::npos) << msg;
  EXPECT_NE(msg.find("truncated"), std::string::npos) << msg;
  EXPECT_NE(msg.find(std::to_string(small_net().parameter_count() * 4 - 7) + " of " +
                     std::to_string(small_net().parameter_count() * 4)),
            std::string::npos)
      << msg;
}

TEST(WeightsFile, TruncatedHeader) {
  const std::string bytes = nn::serialize_weights(small_net());
  const std::string cut = bytes.substr(0, bytes.find("payload "));
  const std::string msg = expect_error(cut.substr(0, cut.size() - 3));  // mid-line
  EXPECT_NE(msg.find("truncated"), std::string::npos) << msg;
  EXPECT_NE(expect_error(cut).find("end_header"), std::string::npos);
}

TEST(WeightsFile, TrailingBytes) {
  const std::string msg = expect_error(nn::serialize_weights(small_net()) + "xyz");
  EXPECT_NE(msg.find("3 unexpected bytes after the payload"), std::string::npos) << msg;
}

TEST(WeightsFile, CorruptedPayloadFailsTheChecksum) {
  std::string bytes = nn::serialize_weights(small_net());
  bytes[payload_start(bytes) + 9] ^= 0x10;
  const std::string msg = expect_error(bytes);
  EXPECT_NE(msg.find("CRC-32"), std::string::npos) << msg;
  EXPECT_NE(msg.find("corrupted"), std::string::npos) << msg;
}

TEST(WeightsFile, NonFiniteParameterIsNamed) {
  std::string bytes = nn::serialize_weights(small_net());
  // layer 1 weight[1][2] is float index 1*3+2 = 5 of the payload.
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(bytes.data() + payload_start(bytes) + 5 * 4, &nan, 4);
  const std::string msg = expect_error(refresh_crc(bytes));
  EXPECT_NE(msg.find("layer 1 weight[1][2] is not finite"), std::string::npos) << msg;
}

TEST(WeightsFile, LayerSizesThatDoNotMatchThePayload) {
  std::string bytes = nn::serialize_weights(small_net());
  bytes.replace(bytes.find("layers 3 4 2"), 12, "layers 3 5 2");
  const std::string msg = expect_error(bytes);
  EXPECT_NE(msg.find("line 13"), std::string::npos) << msg;  // the payload line
  EXPECT_NE(msg.find("does not match the layers"), std::string::npos) << msg;
}

TEST(WeightsFile, InputNamesThatDoNotMatchTheLayers) {
  std::string bytes = nn::serialize_weights(small_net());
  const std::size_t a = bytes.find("input u_egr");
  bytes.erase(a, bytes.find('\n', a) + 1 - a);
  const std::string msg = expect_error(bytes);
  EXPECT_NE(msg.find("3 inputs but 2 input names"), std::string::npos) << msg;
}

TEST(WeightsFile, ActivationCountMismatch) {
  std::string bytes = nn::serialize_weights(small_net());
  bytes.replace(bytes.find("activations relu linear"), 23, "activations relu");
  EXPECT_NE(expect_error(bytes).find("1 activations for 2 layers"), std::string::npos);
}

TEST(WeightsFile, BadHeaderLines) {
  const std::string good = nn::serialize_weights(small_net());
  auto with = [&](const std::string& from, const std::string& to) {
    std::string b = good;
    b.replace(b.find(from), from.size(), to);
    return expect_error(b);
  };
  EXPECT_NE(with("dieselmpc-nn-weights 1", "dieselmpc-nn-weights 2").find("version '2' is not supported"), std::string::npos);
  EXPECT_NE(with("dieselmpc-nn-weights 1", "hello").find("not an EmissionsNN weights file"), std::string::npos);
  EXPECT_NE(with("relu linear", "relu softmax").find("unknown activation 'softmax'"), std::string::npos);
  EXPECT_NE(with("kPa 150.25", "kPa abc").find("input 'p_im' mean 'abc' is not a number"), std::string::npos);
  {
    const std::string m = with("rpm 1500 400", "rpm 1500 0");
    EXPECT_NE(m.find("'N_e' std must be > 0"), std::string::npos) << m;
    EXPECT_NE(m.find("line "), std::string::npos) << m;
  }
  EXPECT_NE(with("provenance seed", "bogus seed").find("unknown header key 'bogus'"), std::string::npos);
  EXPECT_NE(with("input N_e", "input p_im").find("'p_im' appears twice"), std::string::npos);
  EXPECT_NE(with("float32le", "float64le").find("expected 'payload float32le"), std::string::npos);
  EXPECT_NE(with("layers 3 4 2", "layers 3 99999999999 2").find("exceeds the limit"), std::string::npos);
  {
    std::string b = good;
    b.replace(b.find("layers 3 4 2"), 12, "layers 3 1000000 1000000 2");
    b.replace(b.find("activations relu linear"), 23, "activations relu relu linear");
    EXPECT_NE(expect_error(b).find("parameters is beyond any EmissionsNN"), std::string::npos);
  }
  EXPECT_NE(with("layers 3 4 2", "layers 3 -4 2").find("not a positive integer"), std::string::npos);
}

TEST(WeightsFile, GarbageAndEmpty) {
  EXPECT_NE(expect_error("").find("empty"), std::string::npos);
  std::string garbage(5000, '\0');
  for (std::size_t i = 0; i < garbage.size(); ++i) garbage[i] = static_cast<char>((i * 2654435761u) >> 13);
  garbage[0] = 'x';
  const std::string m = expect_error(garbage);
  EXPECT_TRUE(m.find("not an EmissionsNN weights file") != std::string::npos || m.find("not terminated") != std::string::npos) << m;
}

TEST(WeightsFile, SerializeRefusesAnInconsistentNetwork) {
  nn::NetworkWeights w = small_net();
  w.layers[1].bias.pop_back();
  EXPECT_THROW(nn::serialize_weights(w), nn::WeightsError);
  w = small_net();
  w.outputs[0].name = "with blank";
  EXPECT_THROW(nn::serialize_weights(w), nn::WeightsError);
}

TEST(WeightsFile, InputRangesRoundTripAndAreOptional) {
  nn::NetworkWeights w = small_net();
  EXPECT_FALSE(w.has_input_ranges());
  const nn::NetworkWeights old = nn::parse_weights(nn::serialize_weights(w), "old.weights");  // no input_range lines
  EXPECT_FALSE(old.has_input_ranges());
  const double lo[3] = {101.3, 600, 0}, hi[3] = {330.25, 2000, 99.5};
  for (std::size_t k = 0; k < 3; ++k) {
    w.inputs[k].has_range = true;
    w.inputs[k].range_min = lo[k];
    w.inputs[k].range_max = hi[k];
  }
  const std::string bytes = nn::serialize_weights(w);
  EXPECT_NE(bytes.find("input_range p_im 101.3 330.25\n"), std::string::npos);
  const nn::NetworkWeights r = nn::parse_weights(bytes, "new.weights");
  ASSERT_TRUE(r.has_input_ranges());
  for (std::size_t k = 0; k < 3; ++k) {
    EXPECT_EQ(r.inputs[k].range_min, lo[k]);
    EXPECT_EQ(r.inputs[k].range_max, hi[k]);
  }
  // Errors: a range for an unknown input, min above max, twice, or for some inputs only.
  auto with = [&](const std::string& from, const std::string& to) {
    std::string b = bytes;
    b.replace(b.find(from), from.size(), to);
    return b;
  };
  EXPECT_NE(expect_error(with("input_range p_im 101.3", "input_range MAP 101.3")).find("'MAP', which is not an input"),
            std::string::npos);
  EXPECT_NE(expect_error(with("input_range p_im 101.3 330.25", "input_range p_im 400 330.25")).find("min above max"),
            std::string::npos);
  EXPECT_NE(expect_error(with("input_range N_e", "input_range p_im")).find("given twice"), std::string::npos);
  w.inputs[1].has_range = false;
  EXPECT_THROW(nn::serialize_weights(w), nn::WeightsError);  // all or none
}

TEST(WeightsFile, InputLagsRoundTripAndAreChecked) {
  // A network with memory: its third input is the first through a 0.3 s lag (train --input-lags).
  nn::NetworkWeights w = small_net();
  w.inputs[2] = {"p_im_lag0.3s", "kPa", 150.0, 29.0};
  w.inputs[2].lag_source = "p_im";
  w.inputs[2].lag_tau_s = 0.3;
  const std::string bytes = nn::serialize_weights(w);
  EXPECT_NE(bytes.find("input_lag p_im_lag0.3s p_im 0.29999999999999999\n"), std::string::npos);
  const nn::NetworkWeights r = nn::parse_weights(bytes, "memory.weights");
  EXPECT_FALSE(r.inputs[0].is_lag());
  ASSERT_TRUE(r.inputs[2].is_lag());
  EXPECT_EQ(r.inputs[2].lag_source, "p_im");
  EXPECT_EQ(r.inputs[2].lag_tau_s, 0.3);
  EXPECT_EQ(nn::serialize_weights(r), bytes);
  EXPECT_EQ(nn::serialize_weights(small_net()).find("input_lag"), std::string::npos);  // the static network: none

  auto with = [&](const std::string& from, const std::string& to) {
    std::string b = bytes;
    b.replace(b.find(from), from.size(), to);
    return expect_error(b);
  };
  EXPECT_NE(with("input_lag p_im_lag0.3s p_im 0.29999999999999999", "input_lag MAP p_im 0.3").find("'MAP', which is not an input"),
            std::string::npos);
  EXPECT_NE(with("input_lag p_im_lag0.3s p_im 0.29999999999999999", "input_lag p_im_lag0.3s p_im 0").find("must be > 0 s"),
            std::string::npos);
  EXPECT_NE(with("input_lag p_im_lag0.3s p_im 0.29999999999999999", "input_lag p_im_lag0.3s p_im").find("needs: name source"),
            std::string::npos);
  EXPECT_NE(with("input_lag p_im_lag0.3s p_im", "input_lag p_im_lag0.3s p_im_lag0.3s").find("names itself"), std::string::npos);
  EXPECT_NE(with("input_lag p_im_lag0.3s p_im", "input_lag p_im_lag0.3s boost").find("its source 'boost' is not an input"),
            std::string::npos);
  EXPECT_NE(with("input_lag p_im_lag0.3s p_im", "input_lag p_im_lag0.3s N_e").find("is in kPa but its source 'N_e' in rpm"),
            std::string::npos);
  {
    std::string b = bytes;
    const std::string line = "input_lag p_im_lag0.3s p_im 0.29999999999999999\n";
    b.insert(b.find(line), line);
    EXPECT_NE(expect_error(b).find("given twice"), std::string::npos);
  }
  nn::NetworkWeights chained = w;  // a lag of a lag
  chained.inputs[1] = {"p_im_lag1s", "kPa", 150.0, 29.0};
  chained.inputs[1].lag_source = "p_im_lag0.3s";
  chained.inputs[1].lag_tau_s = 1.0;
  EXPECT_THROW(nn::serialize_weights(chained), nn::WeightsError);
}

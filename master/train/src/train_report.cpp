#include "dieselmpc/train/train_report.hpp"
#include "dieselmpc/text/number.hpp"

#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

namespace dieselmpc::train {

ErrorMetrics error_metrics(std::span<const double> y, std::span<const double> p) {
  if (y.size() != p.size()) throw std::invalid_argument("error_metrics: sizes differ");
  ErrorMetrics m;
  m.n = y.size();
  if (m.n == 0) {
    m.mae = m.rmse = m.r2 = m.bias = std::numeric_limits<double>::quiet_NaN();
    return m;
  }
  double mean = 0.0;
  for (double v : y) mean += v;
  mean /= static_cast<double>(m.n);
  double sae = 0.0, sse = 0.0, sst = 0.0, sb = 0.0;
  for (std::size_t i = 0; i < m.n; ++i) {
    const double e = p[i] - y[i];
    sae += std::abs(e);
    sse += e * e;
    sb += e;
    sst += (y[i] - mean) * (y[i] - mean);
  }
  const double n = static_cast<double>(m.n);
  m.mae = sae / n;
  m.rmse = std::sqrt(sse / n);
  m.bias = sb / n;
  m.r2 = sst > 0.0 ? 1.0 - sse / sst : std::numeric_limits<double>::quiet_NaN();
  return m;
}

namespace {
}  // namespace

std::string metrics_csv(const std::vector<MetricsRow>& rows) {
  std::string s = "subset,output,unit,n,mae,rmse,r2,bias\n";
  for (const auto& r : rows)
    s += "\"" + r.subset + "\"," + r.output + "," + r.unit + "," + std::to_string(r.m.n) + "," + text::general(r.m.mae) + "," +
         text::general(r.m.rmse) + "," + text::general(r.m.r2) + "," + text::general(r.m.bias) + "\n";
  return s;
}

std::string metrics_markdown(const std::vector<MetricsRow>& rows) {
  std::string s = "| subset | output | n | mean abs. error | RMSE | R² | bias |\n|---|---|---:|---:|---:|---:|---:|\n";
  for (const auto& r : rows)
    s += "| " + r.subset + " | " + r.output + " [" + r.unit + "] | " + std::to_string(r.m.n) + " | " +
         text::general(r.m.mae, 4) + " | " + text::general(r.m.rmse, 4) + " | " + text::fixed(r.m.r2, 4) + " | " + text::general(r.m.bias, 3) +
         " |\n";
  return s;
}

}  // namespace dieselmpc::train

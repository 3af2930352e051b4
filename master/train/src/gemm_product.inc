// The body of both GEMM builds, included by gemm.cpp and gemm_avx2_fma.cpp (compiled with different flags).
// Internal linkage, and only raw pointers cross the boundary: no symbol or Eigen type is shared between the
// two builds.
namespace {
void product(bool ta, bool tb, long m, long n, long k, const float* A, long lda, const float* B, long ldb, float* C,
             long ldc) {
  using Mat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic>;
  using CMap = Eigen::Map<const Mat, 0, Eigen::OuterStride<>>;
  using MMap = Eigen::Map<Mat, 0, Eigen::OuterStride<>>;
  const CMap a(A, ta ? k : m, ta ? m : k, Eigen::OuterStride<>(lda));
  const CMap b(B, tb ? n : k, tb ? k : n, Eigen::OuterStride<>(ldb));
  MMap c(C, m, n, Eigen::OuterStride<>(ldc));
  if (!ta && !tb) c.noalias() = a * b;
  else if (!ta && tb) c.noalias() = a * b.transpose();
  else if (ta && !tb) c.noalias() = a.transpose() * b;
  else c.noalias() = a.transpose() * b.transpose();
}
}  // namespace

// Compiled with -mavx512f -mavx512vl -mavx512dq -mavx512bw -mfma (master/train/CMakeLists.txt) and called
// only after the CPU check in gemm().
// Eigen's templates are renamed for this file: an inline template instantiated here and in a baseline file
// would be one symbol to the linker, which keeps one copy, so AVX-512 code could run on the generic path.
// tests/emissionsnn/check_portable_isa.sh checks that no AVX instruction lies outside this file's symbols.
#define Eigen dieselmpc_eigen_avx512
#include <Eigen/Core>

#include "dieselmpc/train/gemm.hpp"

namespace dieselmpc::train {

namespace avx512 {  // a name of its own for the ISA check (the generic build's copy is train::(anonymous))
#include "gemm_product.inc"
}  // namespace avx512

void kernels::gemm_avx512(bool ta, bool tb, long m, long n, long k, const float* A, long lda, const float* B,
                          long ldb, float* C, long ldc) {
  avx512::product(ta, tb, m, n, k, A, lda, B, ldb, C, ldc);
}

}  // namespace dieselmpc::train

#include "products.h"

#include <algorithm>

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define CIRCDIAG_HAVE_AVX2_KERNEL 1
#endif

namespace circdiag {
namespace {
constexpr Eigen::Index kRowsPerBlock = 512;

// True when the block of B (rows [r0, r0 + len) of every column) is all
// zeros: its products are zero and are skipped. A reversal spike's column
// is zero except after the reversals, so most of its blocks are.
bool zero_block(const double* b, Eigen::Index ld_b, Eigen::Index b_cols, Eigen::Index r0, Eigen::Index len) {
  for (Eigen::Index q = 0; q < b_cols; ++q) {
    const double* col = b + q * ld_b + r0;
    for (Eigen::Index r = 0; r < len; ++r)
      if (col[r] != 0) return false;  // a dense block stops at its first row
  }
  return true;
}
}  // namespace

void tall_transpose_product_generic(const double* a, Eigen::Index ld_a, Eigen::Index a_cols, const double* b,
                                    Eigen::Index ld_b, Eigen::Index b_cols, Eigen::Index rows, double* out,
                                    Eigen::Index ld_out) {
  using Matrix = Eigen::Map<const Eigen::MatrixXd, 0, Eigen::OuterStride<>>;
  Eigen::Map<Eigen::MatrixXd, 0, Eigen::OuterStride<>> result(out, a_cols, b_cols, Eigen::OuterStride<>(ld_out));
  result.setZero();
  for (Eigen::Index r0 = 0; r0 < rows; r0 += kRowsPerBlock) {
    const Eigen::Index len = std::min(kRowsPerBlock, rows - r0);
    if (zero_block(b, ld_b, b_cols, r0, len)) continue;
    const Matrix a_block(a + r0, len, a_cols, Eigen::OuterStride<>(ld_a));
    for (Eigen::Index q = 0; q < b_cols; ++q)
      result.col(q).noalias() += a_block.transpose() * Eigen::Map<const Eigen::VectorXd>(b + q * ld_b + r0, len);
  }
}

#ifdef CIRCDIAG_HAVE_AVX2_KERNEL
namespace {

__attribute__((target("avx2,fma"))) inline double horizontal_sum(__m256d v) {
  const __m128d pair = _mm_add_pd(_mm256_castpd256_pd128(v), _mm256_extractf128_pd(v, 1));
  return _mm_cvtsd_f64(_mm_add_sd(pair, _mm_unpackhi_pd(pair, pair)));
}

// One column of A against G columns of B over one block of rows: 2 G
// accumulators of 4 rows each (8 rows per step hide the FMA latency).
template <int G>
__attribute__((target("avx2,fma"))) inline void block_dots(const double* a_col, const double* const* b_cols,
                                                           Eigen::Index len, double* sums) {
  __m256d even[G], odd[G];
  for (int g = 0; g < G; ++g) even[g] = odd[g] = _mm256_setzero_pd();
  Eigen::Index r = 0;
  for (; r + 8 <= len; r += 8) {
    const __m256d x0 = _mm256_loadu_pd(a_col + r), x1 = _mm256_loadu_pd(a_col + r + 4);
    for (int g = 0; g < G; ++g) {
      even[g] = _mm256_fmadd_pd(x0, _mm256_loadu_pd(b_cols[g] + r), even[g]);
      odd[g] = _mm256_fmadd_pd(x1, _mm256_loadu_pd(b_cols[g] + r + 4), odd[g]);
    }
  }
  for (int g = 0; g < G; ++g) {
    double s = horizontal_sum(_mm256_add_pd(even[g], odd[g]));
    for (Eigen::Index t = r; t < len; ++t) s += a_col[t] * b_cols[g][t];
    sums[g] += s;
  }
}

}  // namespace

__attribute__((target("avx2,fma"))) void tall_transpose_product_avx2(const double* a, Eigen::Index ld_a,
                                                                      Eigen::Index a_cols, const double* b,
                                                                      Eigen::Index ld_b, Eigen::Index b_cols,
                                                                      Eigen::Index rows, double* out,
                                                                      Eigen::Index ld_out) {
  for (Eigen::Index q = 0; q < b_cols; ++q)
    for (Eigen::Index j = 0; j < a_cols; ++j) out[q * ld_out + j] = 0;
  for (Eigen::Index r0 = 0; r0 < rows; r0 += kRowsPerBlock) {
    const Eigen::Index len = std::min(kRowsPerBlock, rows - r0);
    if (zero_block(b, ld_b, b_cols, r0, len)) continue;
    for (Eigen::Index q0 = 0; q0 < b_cols; q0 += 4) {
      const int group = static_cast<int>(std::min<Eigen::Index>(4, b_cols - q0));
      const double* b_block[4];
      for (int g = 0; g < group; ++g) b_block[g] = b + (q0 + g) * ld_b + r0;
      for (Eigen::Index j = 0; j < a_cols; ++j) {
        double sums[4] = {0, 0, 0, 0};
        const double* a_col = a + j * ld_a + r0;
        switch (group) {
          case 1: block_dots<1>(a_col, b_block, len, sums); break;
          case 2: block_dots<2>(a_col, b_block, len, sums); break;
          case 3: block_dots<3>(a_col, b_block, len, sums); break;
          default: block_dots<4>(a_col, b_block, len, sums); break;
        }
        for (int g = 0; g < group; ++g) out[(q0 + g) * ld_out + j] += sums[g];
      }
    }
  }
}

bool cpu_has_avx2_fma() {
  static const bool has = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return has;
}
#else
void tall_transpose_product_avx2(const double* a, Eigen::Index ld_a, Eigen::Index a_cols, const double* b,
                                 Eigen::Index ld_b, Eigen::Index b_cols, Eigen::Index rows, double* out,
                                 Eigen::Index ld_out) {
  tall_transpose_product_generic(a, ld_a, a_cols, b, ld_b, b_cols, rows, out, ld_out);
}
bool cpu_has_avx2_fma() { return false; }
#endif

void tall_transpose_product(const double* a, Eigen::Index ld_a, Eigen::Index a_cols, const double* b,
                            Eigen::Index ld_b, Eigen::Index b_cols, Eigen::Index rows, double* out,
                            Eigen::Index ld_out) {
  if (cpu_has_avx2_fma())
    tall_transpose_product_avx2(a, ld_a, a_cols, b, ld_b, b_cols, rows, out, ld_out);
  else
    tall_transpose_product_generic(a, ld_a, a_cols, b, ld_b, b_cols, rows, out, ld_out);
}

}  // namespace circdiag

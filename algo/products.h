// A^T B for tall, narrow column blocks: the inner products of the fit's
// normal equations and of every candidate the search scores (n rows, a few
// columns). Column-major with leading dimensions, so a column block of a
// larger matrix needs no copy. Allocates nothing; hot path.
#pragma once
#include <Eigen/Dense>

namespace circdiag {

// out (a_cols x b_cols, leading dimension ld_out) = A^T B, where A is
// rows x a_cols (leading dimension ld_a) and B rows x b_cols (ld_b).
// On a CPU with AVX2 and FMA (asked at run time) a 4-wide fused
// multiply-add loop; elsewhere Eigen's matrix-vector products (SSE2, the
// baseline every x86-64 LinuxCNC PC has). Both sum rows in blocks of 512,
// so the blocks of B stay in the L1 cache while A streams once.
void tall_transpose_product(const double* a, Eigen::Index ld_a, Eigen::Index a_cols, const double* b,
                            Eigen::Index ld_b, Eigen::Index b_cols, Eigen::Index rows, double* out,
                            Eigen::Index ld_out);

// The same for Eigen column blocks (any column-major matrix or block with
// contiguous columns: a Matrix, middleCols, a VectorXd).
template <typename A, typename B, typename Out>
void tall_transpose_product(const A& a, const B& b, Out&& out) {
  eigen_assert(a.rows() == b.rows() && out.rows() == a.cols() && out.cols() == b.cols());
  tall_transpose_product(a.data(), a.outerStride(), a.cols(), b.data(), b.outerStride(), b.cols(), a.rows(),
                         out.data(), out.outerStride());
}

// For tests: the two implementations, and whether this CPU can run the AVX2 one.
bool cpu_has_avx2_fma();
void tall_transpose_product_avx2(const double* a, Eigen::Index ld_a, Eigen::Index a_cols, const double* b,
                                 Eigen::Index ld_b, Eigen::Index b_cols, Eigen::Index rows, double* out,
                                 Eigen::Index ld_out);
void tall_transpose_product_generic(const double* a, Eigen::Index ld_a, Eigen::Index a_cols, const double* b,
                                    Eigen::Index ld_b, Eigen::Index b_cols, Eigen::Index rows, double* out,
                                    Eigen::Index ld_out);

}  // namespace circdiag

// The two speed kernels give what the slow, obvious code gives: the
// column products of the fit (AVX2 and the portable path, against a plain
// double loop) and the threaded PNG encoder (decoded by OpenCV's reader,
// pixel for pixel, whatever the band count).
#define BOOST_TEST_MODULE products_png
#include <boost/test/unit_test.hpp>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "png.h"
#include "products.h"

using namespace circdiag;

namespace {

using Kernel = void (*)(const double*, Eigen::Index, Eigen::Index, const double*, Eigen::Index, Eigen::Index,
                        Eigen::Index, double*, Eigen::Index);

void check_kernel(Kernel kernel, const char* which) {
  std::mt19937 rng(7);  // fixed seed
  std::normal_distribution<double> normal(0, 1);
  // Row counts around the 512-row block and the 8-row step; up to 6 columns on the right (two groups of 4).
  for (Eigen::Index rows : {1, 7, 8, 9, 511, 512, 513, 1000, 4099})
    for (Eigen::Index a_cols : {1, 3, 10})
      for (Eigen::Index b_cols : {1, 2, 4, 6}) {
        // Column blocks of larger matrices: leading dimensions bigger than the rows.
        Eigen::MatrixXd a_full(rows + 5, a_cols + 1), b_full(rows + 3, b_cols);
        for (Eigen::Index i = 0; i < a_full.size(); ++i) a_full.data()[i] = normal(rng);
        for (Eigen::Index i = 0; i < b_full.size(); ++i) b_full.data()[i] = normal(rng);
        if (rows > 1100) {  // blocks of zeros (skipped), as in a reversal spike's column
          b_full.middleRows(2 + 512, 512).setZero();
          b_full.col(0).segment(2, 512).setZero();
        }
        Eigen::MatrixXd out = Eigen::MatrixXd::Constant(a_cols + 2, b_cols, 99.0);
        kernel(a_full.data() + 1, a_full.rows(), a_cols, b_full.data() + 2, b_full.rows(), b_cols, rows,
               out.data(), out.rows());
        double worst = 0;
        for (Eigen::Index j = 0; j < a_cols; ++j)
          for (Eigen::Index q = 0; q < b_cols; ++q) {
            long double want = 0, size = 0;
            for (Eigen::Index r = 0; r < rows; ++r) {
              want += static_cast<long double>(a_full(1 + r, j)) * b_full(2 + r, q);
              size += std::fabs(a_full(1 + r, j) * b_full(2 + r, q));
            }
            worst = std::max(worst, static_cast<double>(std::fabs(out(j, q) - want) / (size + 1e-300)));
          }
        BOOST_TEST_INFO(which << ": " << rows << " rows, " << a_cols << " x " << b_cols);
        BOOST_TEST(worst < 1e-13);
        // Rows of `out` below a_cols are not written.
        BOOST_TEST(out(a_cols, 0) == 99.0);
        BOOST_TEST(out(a_cols + 1, b_cols - 1) == 99.0);
      }
}

}  // namespace

BOOST_AUTO_TEST_CASE(portable_column_products_match_a_plain_loop) {
  check_kernel(tall_transpose_product_generic, "portable");
}

BOOST_AUTO_TEST_CASE(avx2_column_products_match_a_plain_loop) {
  if (!cpu_has_avx2_fma()) {
    BOOST_TEST_MESSAGE("this CPU has no AVX2/FMA: only the portable path runs here");
    return;
  }
  check_kernel(tall_transpose_product_avx2, "avx2");
}

BOOST_AUTO_TEST_CASE(png_decodes_to_the_same_pixels_for_any_band_count) {
  for (cv::Size size : {cv::Size(1, 1), cv::Size(3, 17), cv::Size(640, 33), cv::Size(1680, 600)}) {
    cv::Mat img(size, CV_8UC3, cv::Scalar(255, 255, 255));
    cv::RNG rng(3);  // fixed seed
    for (int k = 0; k < 40; ++k)
      cv::line(img, cv::Point(rng.uniform(0, size.width), rng.uniform(0, size.height)),
               cv::Point(rng.uniform(0, size.width), rng.uniform(0, size.height)),
               cv::Scalar(rng.uniform(0, 256), rng.uniform(0, 256), rng.uniform(0, 256)), 2, cv::LINE_AA);
    cv::randu(img(cv::Rect(0, 0, std::max(1, size.width / 4), std::max(1, size.height / 4))), 0, 256);
    for (int threads : {1, 2, 3, 8}) {
      std::vector<unsigned char> png;
      std::string err;
      BOOST_REQUIRE_MESSAGE(encode_png(img, threads, png, err), err);
      cv::Mat back = cv::imdecode(png, cv::IMREAD_UNCHANGED);
      BOOST_TEST_INFO(size.width << " x " << size.height << ", " << threads << " threads");
      BOOST_REQUIRE(back.size() == img.size());
      BOOST_REQUIRE(back.type() == CV_8UC3);
      BOOST_TEST(cv::norm(back, img, cv::NORM_INF) == 0);
    }
  }
}

BOOST_AUTO_TEST_CASE(png_refuses_what_it_cannot_encode) {
  std::vector<unsigned char> png;
  std::string err;
  BOOST_TEST(!encode_png(cv::Mat(), 2, png, err));
  BOOST_TEST(err.find("cannot encode") != std::string::npos);
  BOOST_TEST(!encode_png(cv::Mat(4, 4, CV_8UC1, cv::Scalar(0)), 2, png, err));
}

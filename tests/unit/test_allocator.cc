// The heap policy (algo/allocator.h): a second analysis of a long test
// reuses the first one's memory instead of faulting in fresh pages.
#define BOOST_TEST_MODULE allocator
#include <sys/resource.h>

#include <Eigen/Dense>
#include <boost/test/unit_test.hpp>

#include "allocator.h"

namespace {

long minor_faults() {
  struct rusage u;
  getrusage(RUSAGE_SELF, &u);
  return u.ru_minflt;
}

// A 1 M-row x 8-column design, written in full, as a fit does.
long faults_of_one_design() {
  const long before = minor_faults();
  Eigen::MatrixXd design(1000000, 8);
  design.setConstant(1.0);
  BOOST_REQUIRE_EQUAL(design(999999, 7), 1.0);
  return minor_faults() - before;
}

}  // namespace

BOOST_AUTO_TEST_CASE(a_second_64_mb_design_reuses_the_first_ones_pages) {
#if defined(__SANITIZE_ADDRESS__)
  BOOST_TEST_MESSAGE("skipped: AddressSanitizer brings its own allocator");
  return;
#endif
  BOOST_REQUIRE(circdiag::tune_malloc_for_analysis());
  const long first = faults_of_one_design(), second = faults_of_one_design();
  BOOST_TEST_MESSAGE("page faults: first design " << first << ", second " << second);
  // 64 MB are 16 384 pages of 4 kB (32 of 2 MB, with transparent huge
  // pages): the first design faults them in, the second finds them resident.
  BOOST_TEST(first >= 32);
  BOOST_TEST(second < first / 20);
}

// Hot paths allocate nothing they could allocate once: every effect's
// design() into preallocated columns, and the search's inner loop (scoring
// one candidate against a fitted model). Counted with a replaced global
// operator new.
#define BOOST_TEST_MODULE no_allocation_in_hot_paths
#include <atomic>
#include <boost/test/unit_test.hpp>
#include <cstdlib>

#include "analysis.h"
#include "products.h"
#include "simulator.h"

// Every allocation of the process goes through malloc (operator new and
// Eigen's aligned allocator both call it): this executable's malloc
// interposes glibc's and counts while `counting` is set.
namespace {
std::atomic<bool> counting{false};
std::atomic<long> allocations{0};
}  // namespace

extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* malloc(std::size_t n) {
  if (counting) ++allocations;
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t size) {
  if (counting) ++allocations;
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t n) {
  if (counting) ++allocations;
  return __libc_realloc(p, n);
}
}

using namespace circdiag;

struct Machine {
  Trajectory traj;
  CircleTest test;
  Machine() {
    EffectValues v;
    std::string err;
    parse_effect_values("backlash_x=6,squareness=20,cyclic_y=2", v, err);
    SimOptions o;
    simulate(o, v, traj, err);
    find_circle_test(traj, test, err);
  }
};

BOOST_AUTO_TEST_CASE(effect_designs_allocate_nothing) {
  Machine m;
  FitContext ctx{m.traj, m.test};
  for (const auto& e : effect_library()) {
    Eigen::MatrixXd cols(static_cast<Eigen::Index>(m.test.samples()), e->columns());
    double nonlinear = 0;
    for (const auto& p : e->params())
      if (p.name == e->nonlinear_param()) nonlinear = p.default_value;
    if (e->shape_depends_on_size()) nonlinear = 5;
    allocations = 0;
    counting = true;
    e->design(ctx, nonlinear, cols);
    counting = false;
    BOOST_TEST(allocations.load() == 0, e->name() << "::design allocated " << allocations.load() << " times");
  }
}

BOOST_AUTO_TEST_CASE(search_inner_loop_allocates_nothing) {
  Machine m;
  FitContext ctx{m.traj, m.test};
  std::vector<ModelTerm> terms;
  bool all = false;
  std::string err;
  parse_model_terms("default", terms, all, err);
  FitResult base = fit_model(ctx, terms);
  BOOST_REQUIRE(base.status == FitStatus::ok);
  ModelExtender extender(ctx, base);
  BOOST_REQUIRE(extender.ready());
  const Effect* cyclic = find_effect("cyclic_y");
  Eigen::MatrixXd cols(static_cast<Eigen::Index>(m.test.samples()), cyclic->columns());
  double best = 0, best_pitch = 0;
  allocations = 0;
  counting = true;
  for (double pitch = 5; pitch < 15; pitch += 0.1) {  // what the search does per candidate
    cyclic->design(ctx, pitch, cols);
    double s = extender.score(cols);
    if (s > best) {
      best = s;
      best_pitch = pitch;
    }
  }
  counting = false;
  BOOST_TEST(allocations.load() == 0, "the candidate loop allocated " << allocations.load() << " times");
  BOOST_TEST(std::fabs(best_pitch - 10) < 0.15);  // and it finds the injected pitch
}

// The column products under the fit and every score, on both paths (the
// AVX2 one where the CPU has it, the portable one everywhere).
BOOST_AUTO_TEST_CASE(column_products_allocate_nothing) {
  Eigen::MatrixXd design = Eigen::MatrixXd::Random(40000, 9), cols = Eigen::MatrixXd::Random(40000, 4);
  Eigen::MatrixXd out(9, 4);
  allocations = 0;
  counting = true;
  tall_transpose_product_generic(design.data(), design.rows(), design.cols(), cols.data(), cols.rows(), cols.cols(),
                                 design.rows(), out.data(), out.rows());
  if (cpu_has_avx2_fma())
    tall_transpose_product_avx2(design.data(), design.rows(), design.cols(), cols.data(), cols.rows(), cols.cols(),
                                design.rows(), out.data(), out.rows());
  tall_transpose_product(design, cols, out);
  counting = false;
  BOOST_TEST(allocations.load() == 0, "the column products allocated " << allocations.load() << " times");
}

BOOST_AUTO_TEST_CASE(the_counter_sees_allocations) {
  allocations = 0;
  counting = true;
  Eigen::MatrixXd heap(100, 3);  // an Eigen heap allocation must be counted
  counting = false;
  heap.setZero();
  BOOST_TEST(allocations.load() >= 1);
}

#include "series.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <thread>

#include "circle_test.h"
#include "effect.h"
#include "fit.h"
#include "uncertainty.h"

namespace circdiag {

namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string base_name(const std::string& path) {
  const std::size_t slash = path.find_last_of('/');
  return slash == std::string::npos ? path : path.substr(slash + 1);
}

// The series' --effects for one test: a series names effects of several
// planes (backlash_z beside backlash_y); each test takes those its plane
// has (default, all and the names of its own axes). An unknown name is kept,
// so that the test's own analysis refuses it with its message.
std::string effects_in_plane(const std::string& list, const PlaneAxes& axes) {
  std::stringstream in(list);
  std::string item, out;
  while (std::getline(in, item, ',')) {
    const std::size_t b = item.find_first_not_of(" \t"), e = item.find_last_not_of(" \t");
    if (b == std::string::npos) continue;
    const std::string trimmed = item.substr(b, e - b + 1);
    const Effect* effect = find_effect(trimmed.substr(0, trimmed.find('.')));
    if (effect && !effect_in_plane(*effect, axes)) continue;
    out += (out.empty() ? "" : ",") + trimmed;
  }
  return out;
}

std::string fixed(double v, int decimals) {
  char b[48];
  std::snprintf(b, sizeof b, "%.*f", decimals, v);
  return b;
}

// One effect of one test in the joint design: its columns go, each times a
// weight, into joint columns.
struct Block {
  int test = 0;
  const Effect* effect = nullptr;
  double nonlinear = 0;
  int joint = -1;     // index into the joint effects, or -1: per test
  int per_test = -1;  // index into the test's per-test effects
  std::vector<std::vector<std::pair<Eigen::Index, double>>> to;  // per effect column
  EffectValues designed_with;  // what its shape read (Effect::shape_reads) when it was designed
};

// The columns of a joint effect (or of one test's per-test effect) in the
// stacked problem, and for servo_mismatch the weights of the axes' lags.
struct ColumnSet {
  std::vector<Eigen::Index> cols;
  Eigen::VectorXd weights;  // empty: the effect's own coefficients, one column each
};

struct Problem {
  std::vector<Eigen::Index> row0, rows;  // per test
  std::vector<double> weight;            // per test: 1 / its own residual RMS
  Eigen::MatrixXd design;                // weighted rows
  Eigen::VectorXd measured;              // weighted
  std::vector<Block> blocks;
  std::map<std::string, Eigen::Index> column_of;
  std::vector<EffectValues> fitted;  // per test: the joint values so far, as its effects see them

  Eigen::Index column(const std::string& key) {
    auto it = column_of.find(key);
    if (it != column_of.end()) return it->second;
    const Eigen::Index c = static_cast<Eigen::Index>(column_of.size());
    column_of[key] = c;
    return c;
  }

  // Adds (or with `sign` -1 removes) a block's columns at its nonlinear value.
  void add(const SeriesTest& t, const Block& b, double sign) {
    const Eigen::Index n = rows[static_cast<std::size_t>(b.test)];
    Eigen::MatrixXd cols(n, b.effect->columns());
    const FitContext ctx{t.traj, t.own.test, &b.designed_with};
    b.effect->design(ctx, b.nonlinear, cols);
    const double w = sign * weight[static_cast<std::size_t>(b.test)];
    for (std::size_t j = 0; j < b.to.size(); ++j)
      for (const auto& [col, k] : b.to[j])
        design.block(row0[static_cast<std::size_t>(b.test)], col, n, 1) += (w * k) * cols.col(static_cast<Eigen::Index>(j));
  }

  // A block's columns again at a new nonlinear value, with the values its shape reads now.
  void redesign(const SeriesTest& t, Block& b, double nonlinear) {
    add(t, b, -1);
    b.nonlinear = nonlinear;
    b.designed_with = read_values(fitted[static_cast<std::size_t>(b.test)], b.effect->shape_reads());
    add(t, b, 1);
  }

  // Each test's values as the joint coefficients (the first `linear` of coef) give them.
  void refresh_fitted(const Eigen::VectorXd& coef) {
    for (const Block& b : blocks) {
      Eigen::VectorXd c = Eigen::VectorXd::Zero(b.effect->columns());
      for (std::size_t j = 0; j < b.to.size(); ++j)
        for (const auto& [col, k] : b.to[j])
          if (col < coef.size()) c(static_cast<Eigen::Index>(j)) += k * coef(col);
      fitted[static_cast<std::size_t>(b.test)][b.effect->name()] = b.effect->report(c, b.nonlinear);
    }
  }

  // The blocks whose shapes read values that moved, designed again; true when any was.
  bool redesign_readers(const std::vector<SeriesTest>& tests) {
    bool any = false;
    for (Block& b : blocks) {
      const std::vector<std::string> reads = b.effect->shape_reads();
      if (reads.empty() || !values_moved(b.designed_with, read_values(fitted[static_cast<std::size_t>(b.test)], reads)))
        continue;
      redesign(tests[static_cast<std::size_t>(b.test)], b, b.nonlinear);
      any = true;
    }
    return any;
  }
};

// The stacked problem in blocks of rows: each test's rows cut into the
// sandwich's blocks, and of each block its normal matrix, A^T y and y^T y.
// Every fit of the same columns differently shared (a column split into one
// copy per test) is then a p x p problem: no second pass over the rows.
struct RowBlock {
  std::size_t test = 0;
  Eigen::MatrixXd gram;
  Eigen::VectorXd rhs;
  double yy = 0;
};

std::vector<RowBlock> row_blocks(const Problem& p) {
  std::vector<RowBlock> out;
  for (std::size_t t = 0; t < p.rows.size(); ++t) {
    const int blocks = sandwich_blocks(p.rows[t], UncertaintyOptions{});
    for (int b = 0; b < blocks; ++b) {
      const Eigen::Index r0 = p.row0[t] + p.rows[t] * b / blocks, r1 = p.row0[t] + p.rows[t] * (b + 1) / blocks;
      const auto a = p.design.middleRows(r0, r1 - r0);
      const auto y = p.measured.segment(r0, r1 - r0);
      RowBlock rb;
      rb.test = t;
      rb.gram = a.transpose() * a;
      rb.rhs = a.transpose() * y;
      rb.yy = y.squaredNorm();
      out.push_back(std::move(rb));
    }
  }
  return out;
}

// The fit with the stacked problem's columns mapped, per test, to `q`
// columns (map[t][c]: where column c of test t's rows goes), and the
// covariance of its coefficients: white (each test's own residual
// variance) and block sandwich (each test's blocks), as algo/uncertainty
// does for one test.
bool solve_mapped(const Problem& p, const std::vector<RowBlock>& blocks,
                  const std::vector<std::vector<Eigen::Index>>& map, Eigen::Index q, Eigen::VectorXd& coef,
                  Eigen::MatrixXd& white, Eigen::MatrixXd& sandwich) {
  const Eigen::Index p0 = p.design.cols();
  const std::size_t tests = p.rows.size();
  auto scatter = [&](const Eigen::MatrixXd& m, std::size_t t, Eigen::MatrixXd& into, double k) {
    for (Eigen::Index a = 0; a < p0; ++a)
      for (Eigen::Index b = 0; b < p0; ++b) into(map[t][a], map[t][b]) += k * m(a, b);
  };
  Eigen::MatrixXd g = Eigen::MatrixXd::Zero(q, q), inverse;
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(q);
  std::vector<Eigen::MatrixXd> test_gram(tests, Eigen::MatrixXd::Zero(p0, p0));
  for (const RowBlock& rb : blocks) {
    scatter(rb.gram, rb.test, g, 1);
    for (Eigen::Index a = 0; a < p0; ++a) rhs(map[rb.test][a]) += rb.rhs(a);
    test_gram[rb.test] += rb.gram;
  }
  if (!equilibrated_inverse(g, inverse)) return false;
  coef = inverse * rhs;
  std::vector<Eigen::VectorXd> c(tests, Eigen::VectorXd(p0));  // each test's coefficients of its columns
  for (std::size_t t = 0; t < tests; ++t)
    for (Eigen::Index a = 0; a < p0; ++a) c[t](a) = coef(map[t][a]);
  std::vector<double> rss(tests, 0.0);
  std::vector<Eigen::MatrixXd> meat(tests, Eigen::MatrixXd::Zero(p0, p0));
  std::vector<int> count(tests, 0);
  for (const RowBlock& rb : blocks) {
    const Eigen::VectorXd& ct = c[rb.test];
    rss[rb.test] += rb.yy - 2 * ct.dot(rb.rhs) + ct.dot(rb.gram * ct);
    const Eigen::VectorXd score = rb.rhs - rb.gram * ct;  // A_b^T e_b
    meat[rb.test].noalias() += score * score.transpose();
    ++count[rb.test];
  }
  Eigen::MatrixXd white_meat = Eigen::MatrixXd::Zero(q, q), sandwich_meat = Eigen::MatrixXd::Zero(q, q);
  for (std::size_t t = 0; t < tests; ++t) {
    const Eigen::Index used = (test_gram[t].diagonal().array() > 0).count();
    const double n = static_cast<double>(p.rows[t]), dof = std::max(1.0, n - static_cast<double>(used));
    scatter(test_gram[t], t, white_meat, std::max(0.0, rss[t]) / dof);
    scatter(meat[t], t, sandwich_meat, count[t] / (count[t] - 1.0) * (n - 1) / dof);
  }
  white = inverse * white_meat * inverse;
  sandwich = inverse * sandwich_meat * inverse;
  return coef.allFinite();
}

std::vector<std::vector<Eigen::Index>> identity_map(const Problem& p) {
  std::vector<Eigen::Index> cols(static_cast<std::size_t>(p.design.cols()));
  for (std::size_t a = 0; a < cols.size(); ++a) cols[a] = static_cast<Eigen::Index>(a);
  return std::vector<std::vector<Eigen::Index>>(p.rows.size(), cols);
}

// The joint columns a block's coefficients are made of (for servo_mismatch
// with the weights of the axes' lags).
ColumnSet column_set(const Block& b) {
  ColumnSet set;
  for (const auto& to : b.to)
    for (const auto& [col, w] : to)
      if (std::find(set.cols.begin(), set.cols.end(), col) == set.cols.end()) set.cols.push_back(col);
  if (b.effect->axis_lag_difference()) {
    set.weights = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(set.cols.size()));
    for (const auto& [col, w] : b.to[0])
      set.weights(std::find(set.cols.begin(), set.cols.end(), col) - set.cols.begin()) = w;
  }
  return set;
}

// `nonlinear_col`: the column of the effect's nonlinear parameter in the
// joint problem (the derivative of its part of the model, searched
// jointly), or -1 when it is held at one test's value (its u then null).
FittedEffect report_effect(const Effect& e, const ColumnSet& set, double nonlinear, const Eigen::VectorXd& coef,
                           const Eigen::MatrixXd& white, const Eigen::MatrixXd& sandwich,
                           Eigen::Index nonlinear_col = -1) {
  std::vector<Eigen::Index> cols = set.cols;
  const Eigen::Index k = static_cast<Eigen::Index>(set.cols.size()), m = k + (nonlinear_col >= 0 ? 1 : 0);
  if (nonlinear_col >= 0) cols.push_back(nonlinear_col);
  const Eigen::Index reported = (set.weights.size() ? 1 : k) + (nonlinear_col >= 0 ? 1 : 0);
  Eigen::MatrixXd g = Eigen::MatrixXd::Zero(m, reported);
  if (set.weights.size())
    g.block(0, 0, k, 1) = set.weights;
  else
    g.topLeftCorner(k, k).setIdentity();
  if (nonlinear_col >= 0) g(m - 1, reported - 1) = 1;
  Eigen::VectorXd sub(m);
  Eigen::MatrixXd w(m, m), s(m, m);
  for (Eigen::Index a = 0; a < m; ++a) {
    sub(a) = coef(cols[static_cast<std::size_t>(a)]);
    for (Eigen::Index b = 0; b < m; ++b) {
      w(a, b) = white(cols[static_cast<std::size_t>(a)], cols[static_cast<std::size_t>(b)]);
      s(a, b) = sandwich(cols[static_cast<std::size_t>(a)], cols[static_cast<std::size_t>(b)]);
    }
  }
  if (nonlinear_col >= 0) sub(m - 1) = 0;  // the coordinate is the step from `nonlinear`
  Eigen::VectorXd x = g.transpose() * sub;
  if (nonlinear_col >= 0) x(reported - 1) += nonlinear;
  FittedEffect f;
  f.name = e.name();
  f.nonlinear = nonlinear;
  f.params = e.report(x.head(reported - (nonlinear_col >= 0 ? 1 : 0)), nonlinear);
  const Eigen::MatrixXd wx = g.transpose() * w * g, sx = g.transpose() * s * g;
  f.params_u = reported_uncertainty(e, x, nonlinear_col >= 0, nonlinear, wx, sx);
  // Held at a test's own value: its u is that test's.
  if (const std::string nl = e.nonlinear_param(); !nl.empty() && nonlinear_col < 0) f.params_u[nl] = kNaN;
  return f;
}

// The derivative of joint effect j's part of the model along its nonlinear
// parameter (central differences, as algo/uncertainty does for one test),
// each test's rows weighted, into column `col` of the stacked design.
void nonlinear_derivative(Problem& p, const std::vector<SeriesTest>& tests, int j, Eigen::Index col,
                          const Eigen::VectorXd& coef) {
  p.design.col(col).setZero();
  for (const Block& b : p.blocks) {
    if (b.joint != j) continue;
    const std::size_t t = static_cast<std::size_t>(b.test);
    const Eigen::Index n = p.rows[t];
    const double theta = b.nonlinear, h = std::max(1e-6 * std::fabs(theta), 1e-9);
    const double lo = std::max(theta - h, 0.5 * theta);
    Eigen::MatrixXd plus(n, b.effect->columns()), minus(n, b.effect->columns());
    const FitContext ctx{tests[t].traj, tests[t].own.test, &b.designed_with};
    b.effect->design(ctx, theta + h, plus);
    b.effect->design(ctx, lo, minus);
    Eigen::VectorXd c = Eigen::VectorXd::Zero(b.effect->columns());
    for (std::size_t jj = 0; jj < b.to.size(); ++jj)
      for (const auto& [joint_col, k] : b.to[jj]) c(static_cast<Eigen::Index>(jj)) += k * coef(joint_col);
    p.design.block(p.row0[t], col, n, 1) += p.weight[t] * (plus - minus) * c / (theta + h - lo);
  }
}

const FittedEffect* own_effect(const SeriesTest& t, const std::string& name) {
  for (const FittedEffect& f : t.own.fit.effects)
    if (f.name == name) return &f;
  return nullptr;
}

std::string test_label(const CircleTest& t) {
  std::ostringstream o;
  o << t.plane << " R" << t.radius_mm << " F" << t.feed_mm_min;
  if (t.arc.partial) o << " arc " << fixed(t.arc.arc_deg, 0) << "°";
  return o.str();
}

// What a shared value that differs between tests suggests.
std::string suggestion(const JointEffect& je, const std::vector<const SeriesTest*>& tests) {
  bool feeds = false, places = false;
  for (const SeriesTest* t : tests) {
    const CircleTest& a = tests[0]->own.test;
    const CircleTest& b = t->own.test;
    feeds = feeds || std::fabs(a.feed_mm_min - b.feed_mm_min) > 1e-3 * a.feed_mm_min;
    places = places || a.plane != b.plane || std::fabs(a.center_x_mm - b.center_x_mm) > 1e-3 ||
             std::fabs(a.center_y_mm - b.center_y_mm) > 1e-3 || std::fabs(a.radius_mm - b.radius_mm) > 1e-3;
  }
  const Effect* e = find_effect(je.effect);
  const std::string where = places ? " where the tests run (plane, height, stretch of travel)" : "";
  if (!feeds && !places)
    return "the tests ran at the same feed over the same circle: the machine changed between them (temperature, "
           "a clamp or a gib that moved, a crash)";
  const std::string hint = e ? e->disagreement_hint(feeds, places, where) : "";
  if (!hint.empty()) return hint;
  return "the tests disagree beyond their uncertainties: the machine changed between them, or the model lacks an "
         "effect";
}

// Each test's value of joint effect j with everything else as in `base`
// (a column map): j's columns split into one copy per test (the split map
// is left in `split`, its width in `q`).
std::vector<std::pair<int, FittedEffect>> split_values(const Problem& p, const std::vector<RowBlock>& blocks,
                                                       const std::vector<std::vector<Eigen::Index>>& base,
                                                       Eigen::Index base_q, int j,
                                                       std::vector<std::vector<Eigen::Index>>& split, Eigen::Index& q) {
  std::vector<std::pair<int, FittedEffect>> out;
  split = base;
  q = base_q;
  std::vector<std::pair<const Block*, ColumnSet>> sets;
  bool first = true;
  for (const Block& b : p.blocks) {
    if (b.joint != j) continue;
    ColumnSet set = column_set(b);
    const std::size_t t = static_cast<std::size_t>(b.test);
    for (Eigen::Index& col : set.cols) {
      const Eigen::Index stacked = col;
      if (!first) split[t][static_cast<std::size_t>(stacked)] = q++;
      col = split[t][static_cast<std::size_t>(stacked)];
    }
    first = false;
    sets.push_back({&b, set});
  }
  Eigen::VectorXd coef;
  Eigen::MatrixXd white, sandwich;
  if (sets.size() < 2 || !solve_mapped(p, blocks, split, q, coef, white, sandwich)) return out;
  for (const auto& [b, set] : sets) {
    FittedEffect f = report_effect(*b->effect, set, b->nonlinear, coef, white, sandwich);
    // The radial deviation (RMS, µm) one unit of its first coefficient makes in this test.
    const std::size_t t = static_cast<std::size_t>(b->test);
    Eigen::Index stacked = 0;
    while (split[t][static_cast<std::size_t>(stacked)] != set.cols[0]) ++stacked;
    double ss = 0;
    for (const RowBlock& rb : blocks)
      if (rb.test == t) ss += rb.gram(stacked, stacked);
    const double g = set.weights.size() ? std::fabs(set.weights(0)) : 1.0;
    f.contribution_um = g * std::sqrt(ss / static_cast<double>(p.rows[t])) / p.weight[t];
    out.push_back({b->test, f});
  }
  return out;
}

// Below this radial size (RMS) a difference between two tests' values is
// no finding, whatever its uncertainties say: the model's own
// approximations are of that order.
constexpr double kMinDifferenceUm = 0.1;

// The most inconsistent shared effect first (the largest difference of two
// tests' values in combined uncertainties); then, with that one free per
// test (so that it drags no other value with it), the next, while one is
// above `sigma`.
// Leaves in `base` / `base_q` the column map with every flagged effect
// free per test, and their indices in `flagged`.
// Also leaves in `scatter` each shared effect's Birge ratio from the
// first pass (everything else shared): sqrt(chi² / (k - 1)) of its k
// tests' own values about their weighted mean, at least 1 (1 with fewer
// than two values).
void find_inconsistencies(const Problem& p, const std::vector<RowBlock>& blocks, SeriesResult& r, double sigma,
                          std::vector<std::vector<Eigen::Index>>& base, Eigen::Index& base_q,
                          std::set<std::size_t>& flagged, std::vector<double>& scatter) {
  std::vector<std::vector<Eigen::Index>> split, best_split;
  base = identity_map(p);
  base_q = p.design.cols();
  Eigen::Index q = 0, best_q = 0;
  flagged.clear();
  scatter.assign(r.effects.size(), 1.0);
  for (bool first_pass = true;; first_pass = false) {
    double worst_z = 0;
    std::size_t worst_j = 0;
    std::vector<InconsistentValue> worst_values;
    std::vector<const SeriesTest*> worst_tests;
    for (std::size_t j = 0; j < r.effects.size(); ++j) {
      const JointEffect& je = r.effects[j];
      if (je.sharing == Sharing::per_test || je.tests.size() < 2 || flagged.count(j)) continue;
      const Effect* e = find_effect(je.effect);
      const std::string param = e->params()[0].name;
      std::vector<InconsistentValue> values;
      std::vector<const SeriesTest*> tests;
      std::vector<double> unit_um;
      for (const auto& [t, f] : split_values(p, blocks, base, base_q, static_cast<int>(j), split, q)) {
        if (!f.params.count(param) || !f.params_u.count(param)) continue;
        const double u = f.params_u.at(param);
        if (!std::isfinite(u) || !(u > 0)) continue;
        values.push_back({t, f.params.at(param), u});
        tests.push_back(&r.tests[static_cast<std::size_t>(t)]);
        unit_um.push_back(f.contribution_um);
      }
      if (first_pass && values.size() >= 2) {
        double sw = 0, swx = 0;
        for (const InconsistentValue& v : values) {
          sw += 1 / (v.u * v.u);
          swx += v.value / (v.u * v.u);
        }
        double chi2 = 0;
        for (const InconsistentValue& v : values) chi2 += std::pow((v.value - swx / sw) / v.u, 2);
        scatter[j] = std::max(1.0, std::sqrt(chi2 / static_cast<double>(values.size() - 1)));
      }
      double worst = 0;
      for (std::size_t a = 0; a < values.size(); ++a)
        for (std::size_t b = a + 1; b < values.size(); ++b) {
          const double diff = std::fabs(values[a].value - values[b].value);
          if (diff * 0.5 * (unit_um[a] + unit_um[b]) < kMinDifferenceUm) continue;
          worst = std::max(worst, diff / std::hypot(values[a].u, values[b].u));
        }
      if (worst > worst_z) {
        worst_z = worst;
        worst_j = j;
        worst_values = values;
        worst_tests = tests;
        best_split.swap(split);
        best_q = q;
      }
    }
    if (!(worst_z > sigma)) return;
    flagged.insert(worst_j);
    base.swap(best_split);
    base_q = best_q;
    const JointEffect& je = r.effects[worst_j];
    const ParamSpec spec = find_effect(je.effect)->params()[0];
    Inconsistency inc;
    inc.effect = je.fitted.name;
    inc.param = spec.name;
    inc.joint = je.fitted.params.count(spec.name) ? je.fitted.params.at(spec.name) : kNaN;
    inc.joint_u = je.fitted.params_u.count(spec.name) ? je.fitted.params_u.at(spec.name) : kNaN;
    inc.values = worst_values;
    std::string text = inc.effect + " ";
    for (std::size_t i = 0; i < worst_values.size(); ++i)
      text += (i ? ", " : "") + text_value_with_u(worst_values[i].value, worst_values[i].u, spec.unit) + " in " +
              r.tests[static_cast<std::size_t>(worst_values[i].test)].label;
    inc.note = text + ": " + suggestion(je, worst_tests);
    r.inconsistencies.push_back(inc);
  }
}

void split_radius(SeriesResult& r) {
  RadiusSplit& s = r.radius_split;
  // dr_t = R_t ε + (-R_t ω_t² / 2) τ²: µm per ppm, µm per ms².
  std::vector<std::array<double, 3>> rows;  // a, b, dr
  std::vector<double> u;
  double omega_lo = 1e300, omega_hi = 0, lag = 0;
  for (const SeriesTest& t : r.tests) {
    lag += t.own.test.lag_s * 1e3 / static_cast<double>(r.tests.size());
    for (const FittedEffect& f : t.per_test)
      if (f.name == "radius" && f.params_u.count("dr") && std::isfinite(f.params_u.at("dr"))) {
        const double R = t.own.test.radius_mm, omega = t.own.test.feed_mm_min / 60.0 / R;
        rows.push_back({R * 1e-3, -R * omega * omega * 5e-4, f.params.at("dr")});
        u.push_back(std::max(f.params_u.at("dr"), 1e-6));
        omega_lo = std::min(omega_lo, omega);
        omega_hi = std::max(omega_hi, omega);
      }
  }
  s.measured_lag_ms = lag;
  if (rows.size() < 2 || !(omega_hi > 1.1 * omega_lo)) {
    s.note = "the tests run at one angular rate F/R: the servo lag's shrinking (R (ωτ)²/2) cannot be told from a "
             "length error; two feeds (or two radii at one feed) tell them apart";
    return;
  }
  Eigen::Matrix2d n = Eigen::Matrix2d::Zero();
  Eigen::Vector2d rhs = Eigen::Vector2d::Zero();
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const Eigen::Vector2d x(rows[i][0], rows[i][1]);
    const double w = 1 / (u[i] * u[i]);
    n += w * x * x.transpose();
    rhs += w * x * rows[i][2];
  }
  const Eigen::Matrix2d cov = n.inverse();
  const Eigen::Vector2d sol = cov * rhs;
  double chi2 = 0;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const double e = rows[i][2] - rows[i][0] * sol(0) - rows[i][1] * sol(1);
    chi2 += e * e / (u[i] * u[i]);
  }
  const double inflate = rows.size() > 2 ? std::max(1.0, chi2 / static_cast<double>(rows.size() - 2)) : 1.0;
  s.separable = true;
  s.length_ppm = sol(0);
  s.length_ppm_u = std::sqrt(cov(0, 0) * inflate);
  const double tau2 = sol(1), tau2_u = std::sqrt(cov(1, 1) * inflate);
  s.lag_ms = tau2 > 0 ? std::sqrt(tau2) : 0;
  s.lag_ms_u = tau2 > 0 ? tau2_u / (2 * s.lag_ms) : std::sqrt(tau2_u);
  s.note = "radius errors split by the tests' angular rates: a length error scales with R, the lag's shrinking "
           "with R ω²";
}

}  // namespace

Sharing effect_sharing(const std::string& effect) {
  const Effect* e = find_effect(effect);
  if (e && e->per_test()) return Sharing::per_test;
  if (e && e->axis_lag_difference()) return Sharing::axis_lag;
  return e && e->axis() >= 0 ? Sharing::axis : Sharing::plane;
}

std::string joined_effect_name(const std::string& effect, const CircleTest& t) {
  const Sharing s = effect_sharing(effect);
  return s == Sharing::plane || s == Sharing::axis_lag ? effect + "_" + lower(t.plane) : effect;
}

bool analyze_series(const std::vector<std::string>& files, const SeriesOptions& options, SeriesResult& out,
                    std::string& error) {
  if (files.size() < 2) {
    error = "a series needs at least 2 test files (got " + std::to_string(files.size()) + ")";
    return false;
  }
  std::vector<Trajectory> trajs(files.size());
  for (std::size_t i = 0; i < files.size(); ++i)
    if (!load_trajectory(files[i], trajs[i], error)) return false;
  return analyze_series(std::move(trajs), files, options, out, error);
}

bool analyze_series(std::vector<Trajectory> trajs, const std::vector<std::string>& labels,
                    const SeriesOptions& options, SeriesResult& out, std::string& error) {
  out = SeriesResult{};
  if (trajs.size() < 2 || labels.size() != trajs.size()) {
    error = "a series needs at least 2 test files (got " + std::to_string(trajs.size()) + ")";
    return false;
  }
  // Each test alone, on up to `threads` threads (each its own slot).
  out.tests.resize(trajs.size());
  std::vector<std::string> errors(trajs.size());
  std::vector<char> ok(trajs.size(), 0);
  std::atomic<std::size_t> next{0};
  auto work = [&] {
    for (std::size_t i; (i = next++) < trajs.size();) {
      SeriesTest& t = out.tests[i];
      t.file = labels[i];
      t.traj = std::move(trajs[i]);
      AnalysisOptions own = options.analysis;
      own.effects = effects_in_plane(own.effects, t.traj.axes);
      ok[i] = analyze(t.traj, own, t.own, errors[i]);
    }
  };
  const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
  const std::size_t threads = std::min<std::size_t>(
      trajs.size(), options.analysis.threads > 0 ? static_cast<std::size_t>(options.analysis.threads) : std::min(cores, 4u));
  std::vector<std::thread> helpers;
  for (std::size_t k = 1; k < threads; ++k) helpers.emplace_back(work);
  work();
  for (std::thread& h : helpers) h.join();
  for (std::size_t i = 0; i < ok.size(); ++i)
    if (!ok[i]) {
      error = labels[i] + ": " + errors[i];
      return false;
    }
  // One machine, one kind of measurement, one unit.
  const TraceHeader& h0 = out.tests[0].traj.header;
  for (const SeriesTest& t : out.tests) {
    const TraceHeader& h = t.traj.header;
    if (!h.machine.empty() && !h0.machine.empty() && h.machine != h0.machine) {
      error = t.file + ": machine '" + h.machine + "', but " + out.tests[0].file + " is of '" + h0.machine +
              "': a series is of one machine";
      return false;
    }
    if (h.source != h0.source) {
      error = t.file + ": measured by '" + (h.source.empty() ? "unknown" : h.source) + "', " + out.tests[0].file +
              " by '" + (h0.source.empty() ? "unknown" : h0.source) + "': a series needs one kind of measurement";
      return false;
    }
    // `diameter_mode` says what the program used (a lathe's G7); the columns
    // are in radius either way (docs/planes-and-arcs.md), so G7 and G8 tests
    // of one lathe belong to one series.
  }
  {
    std::map<std::string, int> seen;
    for (SeriesTest& t : out.tests) ++seen[test_label(t.own.test)];
    for (SeriesTest& t : out.tests) {
      t.label = test_label(t.own.test);
      if (seen[t.label] > 1) t.label += " (" + base_name(t.file) + ")";
    }
  }

  // The joint model: every test's own fitted effects, their parameters
  // shared by joined name.
  Problem p;
  std::map<std::string, int> joint_of;
  std::set<char> lag_axes;
  for (const SeriesTest& t : out.tests)
    for (const FittedEffect& f : t.own.fit.effects)
      if (effect_sharing(f.name) == Sharing::axis_lag) {
        lag_axes.insert(t.own.test.axes[0]);
        lag_axes.insert(t.own.test.axes[1]);
      }
  const char lag_reference = lag_axes.empty() ? 0 : *lag_axes.begin();  // its lag is the zero of the others
  // Joint effects in the library's order.
  for (const auto& lib : effect_library())
    for (std::size_t ti = 0; ti < out.tests.size(); ++ti) {
      const SeriesTest& t = out.tests[ti];
      const FittedEffect* f = own_effect(t, lib->name());
      if (!f) continue;
      Block b;
      b.test = static_cast<int>(ti);
      b.effect = lib.get();
      b.nonlinear = f->nonlinear;
      b.to.resize(static_cast<std::size_t>(lib->columns()));
      const Sharing sharing = effect_sharing(lib->name());
      const std::string joined = joined_effect_name(lib->name(), t.own.test);
      if (sharing == Sharing::per_test) {
        b.per_test = static_cast<int>(out.tests[ti].per_test.size());
        out.tests[ti].per_test.push_back(FittedEffect{});
        for (int j = 0; j < lib->columns(); ++j)
          b.to[static_cast<std::size_t>(j)].push_back(
              {p.column(joined + "#" + std::to_string(ti) + "." + std::to_string(j)), 1.0});
      } else {
        auto it = joint_of.find(joined);
        if (it == joint_of.end()) {
          it = joint_of.emplace(joined, static_cast<int>(out.effects.size())).first;
          JointEffect je;
          je.fitted.name = joined;
          je.effect = lib->name();
          je.sharing = sharing;
          out.effects.push_back(je);
        }
        b.joint = it->second;
        out.effects[static_cast<std::size_t>(b.joint)].tests.push_back(b.test);
        if (sharing == Sharing::axis_lag) {  // the plane's first axis's lag minus its second's
          for (int a = 0; a < 2; ++a) {
            const char axis = t.own.test.axes[a];
            if (axis != lag_reference) b.to[0].push_back({p.column(std::string("lag_") + axis), a == 0 ? 1.0 : -1.0});
          }
        } else {
          for (int j = 0; j < lib->columns(); ++j)
            b.to[static_cast<std::size_t>(j)].push_back({p.column(joined + "." + std::to_string(j)), 1.0});
        }
      }
      p.blocks.push_back(b);
    }
  // A shared nonlinear parameter: the value of the test that sees the effect best.
  for (std::size_t j = 0; j < out.effects.size(); ++j) {
    const Effect* e = find_effect(out.effects[j].effect);
    if (e->nonlinear_param().empty() || e->shape_depends_on_size()) continue;
    double best = -1, value = 0;
    for (const Block& b : p.blocks)
      if (b.joint == static_cast<int>(j)) {
        const FittedEffect* f = own_effect(out.tests[static_cast<std::size_t>(b.test)], e->name());
        if (f->significance > best) {
          best = f->significance;
          value = f->nonlinear;
        }
      }
    for (Block& b : p.blocks)
      if (b.joint == static_cast<int>(j)) b.nonlinear = value;
  }

  // The stacked rows, each test's weighted by 1 / its own residual RMS.
  Eigen::Index total = 0;
  for (const SeriesTest& t : out.tests) {
    p.row0.push_back(total);
    p.rows.push_back(static_cast<Eigen::Index>(t.own.test.samples()));
    p.weight.push_back(1 / std::max(t.own.fit.residual_rms_um, 1e-3));
    total += p.rows.back();
  }
  Eigen::Index q = static_cast<Eigen::Index>(p.column_of.size());
  p.design.setZero(total, q);
  p.measured.resize(total);
  for (std::size_t t = 0; t < out.tests.size(); ++t)
    p.measured.segment(p.row0[t], p.rows[t]) =
        p.weight[t] * Eigen::Map<const Eigen::VectorXd>(out.tests[t].own.test.radial_dev_um.data(), p.rows[t]);
  for (const SeriesTest& t : out.tests) p.fitted.push_back(fitted_values(t.own.fit));
  for (Block& b : p.blocks) {
    b.designed_with = read_values(p.fitted[static_cast<std::size_t>(b.test)], b.effect->shape_reads());
    p.add(out.tests[static_cast<std::size_t>(b.test)], b, 1);
  }
  // The high-feed term learned: a servo mismatch's ellipse along the axes
  // (-k v²/R τ̄ Δτ cos 2θ) is in its own columns with the first-order
  // model's k; where the tests' angular rates differ, one more column per
  // plane, v²/R cos 2θ, takes what that k misses, which one test would
  // read as scale mismatch (R/2 cos 2θ: no v).
  std::map<std::string, std::vector<std::size_t>> servo_tests;
  for (const Block& b : p.blocks)
    if (b.effect->axis_lag_difference())
      servo_tests[out.tests[static_cast<std::size_t>(b.test)].own.test.plane].push_back(
          static_cast<std::size_t>(b.test));
  for (const auto& [plane, tests] : servo_tests) {
    double lo = 1e300, hi = 0;
    for (std::size_t t : tests) {
      const CircleTest& c = out.tests[t].own.test;
      lo = std::min(lo, c.feed_mm_min / c.radius_mm);
      hi = std::max(hi, c.feed_mm_min / c.radius_mm);
    }
    if (!(hi > 1.1 * lo)) continue;
    const Eigen::Index col = static_cast<Eigen::Index>(p.column_of.size());
    p.column_of["ellipse_" + plane] = col;
    p.design.conservativeResize(Eigen::NoChange, col + 1);
    p.design.col(col).setZero();
    for (std::size_t t : tests) {
      const CircleTest& c = out.tests[t].own.test;
      for (Eigen::Index r = 0; r < p.rows[t]; ++r) {
        const std::size_t k = c.index[static_cast<std::size_t>(r)];
        const double v2 = c.vx_cmd_mm_s[k] * c.vx_cmd_mm_s[k] + c.vy_cmd_mm_s[k] * c.vy_cmd_mm_s[k];
        const double cs = c.cos_theta[static_cast<std::size_t>(r)], sn = c.sin_theta[static_cast<std::size_t>(r)];
        p.design(p.row0[t] + r, col) = p.weight[t] * -0.5e-3 * v2 / c.radius_mm * (cs * cs - sn * sn);  // µm per ms²
      }
    }
    out.learned.push_back({plane, col, 0, 0});
  }
  out.columns = static_cast<std::size_t>(p.design.cols());
  out.rows = static_cast<std::size_t>(total);

  Eigen::VectorXd coef;
  Eigen::MatrixXd inverse;
  auto solve = [&]() {
    if (!solve_least_squares(p.design, p.measured, coef, &inverse)) {
      error = "the series' model cannot be told apart on these tests (give fewer effects)";
      return false;
    }
    return true;
  };
  if (!solve()) return false;
  // A deadband's shape depends on its size, and a shape that reads other
  // effects' values (a deadband behind a spike) on theirs: iterate with
  // the joint values.
  for (int it = 0; it < 8; ++it) {
    bool changed = false;
    p.refresh_fitted(coef);
    for (Block& b : p.blocks) {
      if (!b.effect->shape_depends_on_size() || b.joint < 0) continue;
      const double size = std::fabs(coef(b.to[0][0].first));
      if (std::fabs(size - b.nonlinear) <= 0.002 * size + 1e-3) continue;
      p.redesign(out.tests[static_cast<std::size_t>(b.test)], b, size);
      changed = true;
    }
    changed = p.redesign_readers(out.tests) || changed;
    if (!changed || !solve()) break;
  }
  if (!coef.allFinite()) return false;
  // A shared nonlinear parameter (a cyclic pitch, a spike's time constant)
  // started at the value of the test that sees it best is searched jointly
  // (Gauss-Newton on the stacked rows, steps bounded to 20 %), and its
  // derivative column stays in the design, so that the covariance of every
  // joint value has it (as algo/uncertainty has it for one test). A
  // parameter the tests cannot resolve (the problem singular with it) stays
  // held, its u null.
  std::map<int, Eigen::Index> nonlinear_col;
  {
    const Eigen::Index linear_q = p.design.cols();
    for (std::size_t j = 0; j < out.effects.size(); ++j) {
      const Effect* e = find_effect(out.effects[j].effect);
      if (e->nonlinear_param().empty() || e->shape_depends_on_size()) continue;
      const Eigen::Index col = static_cast<Eigen::Index>(p.column_of.size());
      p.column_of["nonlinear_" + out.effects[j].fitted.name] = col;
      nonlinear_col[static_cast<int>(j)] = col;
    }
    if (!nonlinear_col.empty()) {
      p.design.conservativeResize(Eigen::NoChange, static_cast<Eigen::Index>(p.column_of.size()));
      Eigen::VectorXd linear_coef = coef, step;
      bool resolved = true;
      for (int it = 0; it < 30 && resolved; ++it) {
        for (const auto& [j, col] : nonlinear_col) nonlinear_derivative(p, out.tests, j, col, linear_coef);
        Eigen::MatrixXd unused;
        resolved = solve_least_squares(p.design, p.measured, step, &unused) && step.allFinite();
        if (!resolved) break;
        bool moved = false;
        for (const auto& [j, col] : nonlinear_col)
          for (Block& b : p.blocks)
            if (b.joint == j) {
              const double theta = b.nonlinear, d = std::clamp(step(col), -0.2 * theta, 0.2 * theta);
              if (std::fabs(d) <= 1e-5 * theta) continue;
              p.redesign(out.tests[static_cast<std::size_t>(b.test)], b, theta + d);
              moved = true;
            }
        linear_coef = step.head(linear_q);
        // The deadband's shape follows its size, which moves with the spike (both right after a
        // reversal), and the shapes that read values follow them.
        p.refresh_fitted(linear_coef);
        for (Block& b : p.blocks) {
          if (!b.effect->shape_depends_on_size() || b.joint < 0) continue;
          const double size = std::fabs(linear_coef(b.to[0][0].first));
          if (std::fabs(size - b.nonlinear) <= 0.002 * size + 1e-3) continue;
          p.redesign(out.tests[static_cast<std::size_t>(b.test)], b, size);
          moved = true;
        }
        moved = p.redesign_readers(out.tests) || moved;
        if (!moved) break;
      }
      if (resolved) {
        for (const auto& [j, col] : nonlinear_col) nonlinear_derivative(p, out.tests, j, col, linear_coef);
        resolved = solve_least_squares(p.design, p.measured, coef, &inverse) && coef.allFinite();
      }
      if (!resolved) {  // held, as before the search: the linear problem alone
        p.design.conservativeResize(Eigen::NoChange, linear_q);
        for (const auto& [j, col] : nonlinear_col) p.column_of.erase("nonlinear_" + out.effects[static_cast<std::size_t>(j)].fitted.name);
        nonlinear_col.clear();
        if (!solve()) return false;
      }
      out.columns = static_cast<std::size_t>(p.design.cols());
    }
  }
  const std::vector<RowBlock> row_stats = row_blocks(p);
  std::vector<std::vector<Eigen::Index>> map = identity_map(p);
  Eigen::Index mapped_q = p.design.cols();
  Eigen::MatrixXd white, sandwich;
  if (!solve_mapped(p, row_stats, map, mapped_q, coef, white, sandwich)) {
    error = "the series' model cannot be told apart on these tests (give fewer effects)";
    return false;
  }

  // Reported values: the joint effects, then each test's own set-up; the
  // residual. First with everything shared; when some shared effect is
  // inconsistent, again with it free per test (so that it drags no other
  // value), its own value left as the shared fit gives it.
  auto report_all = [&](const std::set<std::size_t>& skip) {
    std::vector<double> part_ss(out.effects.size(), 0.0);
    std::vector<Eigen::Index> part_rows(out.effects.size(), 0);
    for (const Block& b : p.blocks) {
      if (b.joint >= 0 && skip.count(static_cast<std::size_t>(b.joint))) continue;
      const std::size_t t = static_cast<std::size_t>(b.test);
      const ColumnSet stacked = column_set(b);
      if (stacked.cols.empty()) continue;
      ColumnSet set = stacked;
      for (Eigen::Index& col : set.cols) col = map[t][static_cast<std::size_t>(col)];
      Eigen::VectorXd part = Eigen::VectorXd::Zero(p.rows[t]);
      for (std::size_t k = 0; k < stacked.cols.size(); ++k)
        part += p.design.block(p.row0[t], stacked.cols[k], p.rows[t], 1) * coef(set.cols[k]);
      part /= p.weight[t];
      const auto nl = b.joint >= 0 ? nonlinear_col.find(b.joint) : nonlinear_col.end();
      FittedEffect f = report_effect(*b.effect, set, b.nonlinear, coef, white, sandwich,
                                     nl == nonlinear_col.end() ? -1 : map[t][static_cast<std::size_t>(nl->second)]);
      if (b.joint >= 0) {
        JointEffect& je = out.effects[static_cast<std::size_t>(b.joint)];
        part_ss[static_cast<std::size_t>(b.joint)] += part.squaredNorm();
        part_rows[static_cast<std::size_t>(b.joint)] += p.rows[t];
        je.fitted.params = f.params;
        je.fitted.params_u = f.params_u;
        je.fitted.nonlinear = f.nonlinear;
      } else {
        b.effect->about_commanded_centre(out.tests[t].own.test, f.params);  // taken about the measured centre
        f.contribution_um = std::sqrt(part.squaredNorm() / static_cast<double>(p.rows[t]));
        out.tests[t].per_test[static_cast<std::size_t>(b.per_test)] = f;
      }
    }
    for (std::size_t j = 0; j < out.effects.size(); ++j)
      if (!skip.count(j))
        out.effects[j].fitted.contribution_um =
            std::sqrt(part_ss[j] / static_cast<double>(std::max<Eigen::Index>(1, part_rows[j])));
    double rss = 0;
    for (std::size_t t = 0; t < out.tests.size(); ++t) {
      Eigen::VectorXd c(p.design.cols());
      for (Eigen::Index a = 0; a < c.size(); ++a) c(a) = coef(map[t][static_cast<std::size_t>(a)]);
      const Eigen::VectorXd e =
          (p.measured.segment(p.row0[t], p.rows[t]) - p.design.middleRows(p.row0[t], p.rows[t]) * c) / p.weight[t];
      out.tests[t].residual_rms_um = std::sqrt(e.squaredNorm() / static_cast<double>(p.rows[t]));
      out.tests[t].noise_um = 1 / p.weight[t];
      rss += e.squaredNorm();
    }
    out.residual_rms_um = std::sqrt(rss / static_cast<double>(total));
    for (LearnedEllipse& l : out.learned) {
      l.ms2 = coef(l.column);
      l.ms2_u = std::sqrt(std::max(white(l.column, l.column), sandwich(l.column, l.column)));
    }
  };
  report_all({});
  std::set<std::size_t> flagged;
  std::vector<double> scatter;
  find_inconsistencies(p, row_stats, out, options.inconsistency_sigma, map, mapped_q, flagged, scatter);
  if (!flagged.empty() && solve_mapped(p, row_stats, map, mapped_q, coef, white, sandwich)) report_all(flagged);
  // Tests whose own values of a shared parameter scatter more than their
  // uncertainties allow (yet within the inconsistency's 4 u) show that the
  // model is only close to the machine, differently in each test: the joint
  // value's u grows by the Birge ratio (docs/series.md). An inconsistent
  // effect's joint value is a compromise: its tests' own values are the reading.
  for (std::size_t j = 0; j < out.effects.size(); ++j)
    for (auto& [param, u] : out.effects[j].fitted.params_u)
      if (!flagged.count(j) && std::isfinite(u)) u *= scatter[j];
  split_radius(out);
  return true;
}

const JointEffect* find_joint(const SeriesResult& r, const std::string& joined_name) {
  for (const JointEffect& e : r.effects)
    if (e.fitted.name == joined_name) return &e;
  return nullptr;
}

std::vector<std::string> series_joined_names(const std::string& effect) {
  std::vector<std::string> names;
  if (effect_sharing(effect) == Sharing::per_test) return names;
  for (const char* plane : {"XY", "ZX", "YZ"}) {
    CircleTest t;
    t.plane = plane;
    const std::string n = joined_effect_name(effect, t);
    if (std::find(names.begin(), names.end(), n) == names.end()) names.push_back(n);
  }
  return names;
}

const Effect* library_effect_of(const std::string& name) {
  if (const Effect* e = find_effect(name)) return e;
  for (const auto& e : effect_library()) {
    const std::vector<std::string> joined = series_joined_names(e->name());
    if (std::find(joined.begin(), joined.end(), name) != joined.end()) return e.get();
  }
  return nullptr;
}

std::vector<std::string> series_pin_names(const std::string& effect, const ParamSpec& param) {
  std::vector<std::string> pins;
  for (const std::string& joined : series_joined_names(effect))
    pins.push_back("series." + param_pin_name(joined, param));
  return pins;
}

Verdict series_verdict(const SeriesResult& r, const Tolerances& tolerances) {
  Verdict v;
  for (const SeriesTest& t : r.tests)
    for (const std::string& reason : t.own.verdict.reasons)
      v.reasons.push_back(t.label + ": " + reason);
  for (const JointEffect& e : r.effects) {
    auto limit = tolerances.effect_max.find(e.effect);
    const Effect* lib = find_effect(e.effect);
    if (limit == tolerances.effect_max.end() || !lib || lib->params().empty()) continue;
    auto value = e.fitted.params.find(lib->params().front().name);
    if (value != e.fitted.params.end() && std::fabs(value->second) > limit->second)
      v.reasons.push_back("series " + e.fitted.name + " " + fixed(value->second, 2) + " exceeds " +
                          fixed(limit->second, 2));
  }
  v.ok = v.reasons.empty();
  return v;
}

namespace {

const char* sharing_name(Sharing s) {
  switch (s) {
    case Sharing::axis: return "axis";
    case Sharing::plane: return "plane";
    case Sharing::axis_lag: return "axis_lag";
    case Sharing::per_test: return "per_test";
  }
  return "?";
}

std::string effect_json(const std::string& library_name, const FittedEffect& f) {
  return "{\"name\": " + json_string(f.name) + ", \"params\": " + json_params(library_name, f.params) +
         ", \"params_u\": " + json_params(library_name, f.params_u) +
         ", \"contribution_um\": " + json_number(f.contribution_um);
}

std::string effect_text(const std::string& library_name, const FittedEffect& f) {
  const Effect* e = find_effect(library_name);
  std::string o;
  if (!e) return o;
  for (const ParamSpec& spec : e->params()) {
    auto it = f.params.find(spec.name);
    if (it == f.params.end()) continue;
    auto u = f.params_u.find(spec.name);
    o += (o.empty() ? "" : ", ") + text_value_with_u(it->second, u == f.params_u.end() ? -1.0 : u->second, spec.unit);
  }
  return o;
}

}  // namespace

std::string series_json(const SeriesResult& r) {
  std::ostringstream o;
  o << "{\n  \"series\": {\"tests\": " << r.tests.size() << ", \"rows\": " << r.rows
    << ", \"columns\": " << r.columns << ", \"residual_rms_um\": " << json_number(r.residual_rms_um);
  if (!r.machine.empty()) o << ", \"machine\": " << json_string(r.machine);
  if (!r.time_utc.empty()) o << ", \"time\": " << json_string(r.time_utc);
  o << "},\n";
  o << "  \"model\": {\"effects\": [";
  for (std::size_t i = 0; i < r.effects.size(); ++i) {
    const JointEffect& e = r.effects[i];
    o << (i ? ",\n      " : "\n      ") << effect_json(e.effect, e.fitted) << ", \"effect\": " << json_string(e.effect)
      << ", \"sharing\": " << json_string(sharing_name(e.sharing)) << ", \"tests\": [";
    for (std::size_t k = 0; k < e.tests.size(); ++k) o << (k ? ", " : "") << e.tests[k];
    o << "]}";
  }
  const RadiusSplit& s = r.radius_split;
  o << "],\n    \"residual_rms_um\": " << json_number(r.residual_rms_um) << ",\n    \"radius_split\": {\"separable\": "
    << (s.separable ? "true" : "false");
  if (s.separable)
    o << ", \"length_ppm\": " << json_number(s.length_ppm) << ", \"length_ppm_u\": " << json_number(s.length_ppm_u)
      << ", \"lag_ms\": " << json_number(s.lag_ms) << ", \"lag_ms_u\": " << json_number(s.lag_ms_u);
  o << ", \"measured_lag_ms\": " << json_number(s.measured_lag_ms) << ", \"note\": " << json_string(s.note) << "}";
  o << ",\n    \"high_feed_ellipse\": [";
  for (std::size_t i = 0; i < r.learned.size(); ++i)
    o << (i ? ", " : "") << "{\"plane\": " << json_string(r.learned[i].plane) << ", \"ms2\": " << json_number(r.learned[i].ms2)
      << ", \"u\": " << json_number(r.learned[i].ms2_u) << "}";
  o << "]},\n";
  o << "  \"joint_tests\": [";
  for (std::size_t i = 0; i < r.tests.size(); ++i) {
    const SeriesTest& t = r.tests[i];
    o << (i ? ",\n    " : "\n    ") << "{\"file\": " << json_string(t.file) << ", \"label\": " << json_string(t.label)
      << ", \"plane\": " << json_string(t.own.test.plane) << ", \"radius_mm\": " << json_number(t.own.test.radius_mm)
      << ", \"feed_mm_min\": " << json_number(t.own.test.feed_mm_min)
      << ", \"residual_rms_um\": " << json_number(t.residual_rms_um)
      << ", \"own_residual_rms_um\": " << json_number(t.own.fit.residual_rms_um)
      << ", \"noise_um\": " << json_number(t.noise_um) << ", \"effects\": [";
    for (std::size_t k = 0; k < t.per_test.size(); ++k)
      o << (k ? ", " : "") << effect_json(t.per_test[k].name, t.per_test[k]) << "}";
    o << "]}";
  }
  o << "],\n  \"inconsistencies\": [";
  for (std::size_t i = 0; i < r.inconsistencies.size(); ++i) {
    const Inconsistency& c = r.inconsistencies[i];
    o << (i ? ",\n    " : "\n    ") << "{\"effect\": " << json_string(c.effect) << ", \"param\": " << json_string(c.param)
      << ", \"joint\": " << json_number(c.joint) << ", \"joint_u\": " << json_number(c.joint_u) << ", \"values\": [";
    for (std::size_t k = 0; k < c.values.size(); ++k)
      o << (k ? ", " : "") << "{\"test\": " << c.values[k].test << ", \"value\": " << json_number(c.values[k].value)
        << ", \"u\": " << json_number(c.values[k].u) << "}";
    o << "], \"note\": " << json_string(c.note) << "}";
  }
  o << "],\n  \"tests\": [";
  for (std::size_t i = 0; i < r.tests.size(); ++i) o << (i ? ",\n" : "\n") << to_json(r.tests[i].own);
  o << "]\n}\n";
  return o.str();
}

std::string series_text(const SeriesResult& r) {
  std::ostringstream o;
  o << "series of " << r.tests.size() << " tests, " << r.rows << " rows fitted jointly\n";
  for (std::size_t i = 0; i < r.tests.size(); ++i) {
    const SeriesTest& t = r.tests[i];
    o << "  [" << i << "] " << t.label << "  " << t.file << ": residual " << fixed(t.residual_rms_um, 2)
      << " µm jointly, " << fixed(t.own.fit.residual_rms_um, 2) << " µm alone\n";
  }
  o << "\njoint model                value ± standard uncertainty          seen by tests\n";
  for (const JointEffect& e : r.effects) {
    std::string seen;
    for (int t : e.tests) seen += (seen.empty() ? "" : ",") + std::to_string(t);
    char line[64];
    std::snprintf(line, sizeof line, "  %-22s ", e.fitted.name.c_str());
    std::string value = effect_text(e.effect, e.fitted);
    o << line << value << std::string(value.size() < 36 ? 36 - value.size() : 1, ' ') << " " << seen << "\n";
  }
  o << "\nper test (centre, radius, drift, ...):\n";
  for (std::size_t i = 0; i < r.tests.size(); ++i)
    for (const FittedEffect& f : r.tests[i].per_test)
      o << "  [" << i << "] " << f.name << " " << effect_text(f.name, f) << "\n";
  const RadiusSplit& s = r.radius_split;
  o << "\nradius split: ";
  if (s.separable)
    o << "length error " << text_value_with_u(s.length_ppm, s.length_ppm_u, "µm/m") << ", lag "
      << text_value_with_u(s.lag_ms, s.lag_ms_u, "ms") << " (measured following lag " << fixed(s.measured_lag_ms, 1)
      << " ms)\n";
  else
    o << s.note << "\n";
  for (const LearnedEllipse& l : r.learned)
    o << "high-feed ellipse learned in " << l.plane << ": " << text_value_with_u(l.ms2, l.ms2_u, "ms²")
      << " of τ̄Δτ beyond the servo mismatch's own (-v²/(2R) τ̄Δτ cos 2θ)\n";
  o << "\ninconsistencies: " << (r.inconsistencies.empty() ? "none" : "") << "\n";
  for (const Inconsistency& c : r.inconsistencies) o << "  " << c.note << "\n";
  o << "joint residual RMS " << fixed(r.residual_rms_um, 2) << " µm\n";
  return o.str();
}

}  // namespace circdiag

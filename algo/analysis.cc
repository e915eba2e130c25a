#include "analysis.h"

#include <algorithm>
#include <cctype>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <future>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>

#include "faults.h"
#include "recognition/machines.h"
#include "recognition/recognize.h"
#include "uncertainty.h"

namespace circdiag {

namespace {

constexpr double kPi = 3.14159265358979323846;

double deg_of(double theta_rad) {
  double d = theta_rad * 180 / kPi;
  while (d < 0) d += 360;
  while (d >= 360) d -= 360;
  return d;
}

// Least-squares centre (and mean radius) of a set of rows: dev ≈ a + cx cosθ + cy sinθ.
Eigen::Vector3d centre_fit(const CircleTest& t, const std::vector<std::size_t>& rows) {
  Eigen::Matrix3d g = Eigen::Matrix3d::Zero();
  Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
  for (std::size_t r : rows) {
    Eigen::Vector3d a(1, t.cos_theta_fb[r], t.sin_theta_fb[r]);
    g += a * a.transpose();
    rhs += a * t.radial_dev_um[r];
  }
  return g.ldlt().solve(rhs);
}

std::vector<std::size_t> rows_of_run(const CircleTest& t, int run) {
  std::vector<std::size_t> rows;
  for (std::size_t r = 0; r < t.samples(); ++r)
    if (run < 0 || t.run_of[r] == run) rows.push_back(r);
  return rows;
}

int run_index(const CircleTest& t, Direction d) {
  for (std::size_t i = 0; i < t.runs.size(); ++i)
    if (t.runs[i].direction == d) return static_cast<int>(i);
  return -1;
}

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

// Mean of a per-row quantity in 1° bins, per direction (NaN where empty).
std::array<std::vector<double>, 2> degree_bins(const CircleTest& t, const Eigen::VectorXd& v) {
  std::array<std::vector<double>, 2> mean{std::vector<double>(360, 0), std::vector<double>(360, 0)};
  std::array<std::vector<int>, 2> cnt{std::vector<int>(360, 0), std::vector<int>(360, 0)};
  for (std::size_t r = 0; r < t.samples(); ++r) {
    int d = t.dir[r] > 0 ? 0 : 1;
    int b = static_cast<int>(deg_of(t.theta_rad[r])) % 360;
    mean[d][b] += v(static_cast<Eigen::Index>(r));
    cnt[d][b]++;
  }
  for (int d = 0; d < 2; ++d)
    for (int b = 0; b < 360; ++b) mean[d][b] = cnt[d][b] ? mean[d][b] / cnt[d][b] : std::nan("");
  return mean;
}

}  // namespace

Iso230 iso230_4(const CircleTest& t) {
  Iso230 iso;
  iso.partial = t.arc.partial;
  auto run_figures = [&](Direction d, IsoRun& out) {
    int run = run_index(t, d);
    if (run < 0) return;
    std::vector<std::size_t> rows = rows_of_run(t, run);
    Eigen::Vector3d c = centre_fit(t, rows);
    double mx = -1e300, mn = 1e300;
    for (std::size_t r : rows) {
      double dev = t.radial_dev_um[r] - c(1) * t.cos_theta_fb[r] - c(2) * t.sin_theta_fb[r];
      mx = std::max(mx, dev);
      mn = std::min(mn, dev);
    }
    out.G_um = mx - mn;
    out.F_max_um = mx;
    out.F_min_um = mn;
  };
  run_figures(Direction::ccw, iso.ccw);
  run_figures(Direction::cw, iso.cw);
  std::vector<std::size_t> rows = rows_of_run(t, -1);
  Eigen::Vector3d c = centre_fit(t, rows);
  Eigen::VectorXd dev(static_cast<Eigen::Index>(t.samples()));
  double mx = -1e300, mn = 1e300;
  for (std::size_t r : rows) {
    dev(static_cast<Eigen::Index>(r)) = t.radial_dev_um[r] - c(1) * t.cos_theta_fb[r] - c(2) * t.sin_theta_fb[r];
    mx = std::max(mx, dev(static_cast<Eigen::Index>(r)));
    mn = std::min(mn, dev(static_cast<Eigen::Index>(r)));
  }
  iso.G_bidirectional_um = mx - mn;
  auto bins = degree_bins(t, dev);
  double h = 0;
  for (int b = 0; b < 360; ++b)
    if (!std::isnan(bins[0][b]) && !std::isnan(bins[1][b])) h = std::max(h, std::fabs(bins[0][b] - bins[1][b]));
  iso.H_um = h;
  return iso;
}

SectorResidual residual_by_sector(const CircleTest& t, const Eigen::VectorXd& residual) {
  SectorResidual s;
  std::array<int, kSectors> nc{}, nw{};
  for (std::size_t r = 0; r < t.samples(); ++r) {
    int k = static_cast<int>(deg_of(t.theta_rad[r]) / (360.0 / kSectors)) % kSectors;
    double v = residual(static_cast<Eigen::Index>(r));
    if (t.dir[r] > 0) {
      s.ccw_rms_um[k] += v * v;
      s.ccw_mean_um[k] += v;
      nc[k]++;
    } else {
      s.cw_rms_um[k] += v * v;
      s.cw_mean_um[k] += v;
      nw[k]++;
    }
  }
  for (int k = 0; k < kSectors; ++k) {
    s.ccw_rms_um[k] = nc[k] ? std::sqrt(s.ccw_rms_um[k] / nc[k]) : 0;
    s.ccw_mean_um[k] = nc[k] ? s.ccw_mean_um[k] / nc[k] : 0;
    s.cw_rms_um[k] = nw[k] ? std::sqrt(s.cw_rms_um[k] / nw[k]) : 0;
    s.cw_mean_um[k] = nw[k] ? s.cw_mean_um[k] / nw[k] : 0;
  }
  return s;
}

namespace {

// Where a residual lives: the extremes of its mean over angle (smoothed over
// 15°), outward or inward, and how the two directions relate.
std::string describe_residual(const CircleTest& t, const Eigen::VectorXd& residual, std::vector<int>* hot_sectors) {
  auto bins = degree_bins(t, residual);
  if (hot_sectors) {
    hot_sectors->clear();
    SectorResidual s = residual_by_sector(t, residual);
    double all = 0;
    for (int k = 0; k < kSectors; ++k) all += (s.ccw_rms_um[k] * s.ccw_rms_um[k] + s.cw_rms_um[k] * s.cw_rms_um[k]) / 2;
    all /= kSectors;
    for (int k = 0; k < kSectors; ++k) {
      double v = (s.ccw_rms_um[k] * s.ccw_rms_um[k] + s.cw_rms_um[k] * s.cw_rms_um[k]) / 2;
      if (v > 1.5 * all) hot_sectors->push_back(k);
    }
  }
  // Relation of the directions.
  double sxy = 0, sxx = 0, syy = 0;
  for (int b = 0; b < 360; ++b) {
    if (std::isnan(bins[0][b]) || std::isnan(bins[1][b])) continue;
    sxy += bins[0][b] * bins[1][b];
    sxx += bins[0][b] * bins[0][b];
    syy += bins[1][b] * bins[1][b];
  }
  double corr = (sxx > 0 && syy > 0) ? sxy / std::sqrt(sxx * syy) : 0;
  std::string relation;
  int described = 2;  // 0: CCW only, 1: CW only, 2: both averaged
  if (sxx > 4 * syy) {
    relation = "mainly in the CCW run";
    described = 0;
  } else if (syy > 4 * sxx) {
    relation = "mainly in the CW run";
    described = 1;
  } else if (corr > 0.5) {
    relation = "the same in both directions";
  } else if (corr < -0.5) {
    relation = "opposite in the two directions (CCW shown)";
    described = 0;
  } else {
    relation = "different in the two directions";
  }
  std::vector<double> curve(360, 0);
  for (int b = 0; b < 360; ++b) {
    double acc = 0;
    int n = 0;
    for (int w = -7; w <= 7; ++w)
      for (int d = 0; d < 2; ++d) {
        if (described != 2 && d != described) continue;
        double v = bins[d][(b + w + 360) % 360];
        if (described == 2 && corr < 0.5) v = std::fabs(v);  // unrelated directions: magnitude
        if (!std::isnan(v)) {
          acc += v;
          ++n;
        }
      }
    curve[b] = n ? acc / n : 0;
  }
  double peak = 0;
  for (double v : curve) peak = std::max(peak, std::fabs(v));
  std::vector<int> outward, inward;
  for (int b = 0; b < 360; ++b) {
    double v = curve[b], a = std::fabs(v);
    if (a < 0.6 * peak || a <= 0) continue;
    bool extreme = true;
    for (int w = -10; w <= 10 && extreme; ++w)
      if (w != 0 && std::fabs(curve[(b + w + 360) % 360]) > a) extreme = false;
    if (!extreme) continue;
    std::vector<int>& list = v > 0 ? outward : inward;
    if (list.empty() || b - list.back() > 20) list.push_back(b);
  }
  auto angles = [](const std::vector<int>& v) {
    std::string s;
    for (std::size_t i = 0; i < v.size(); ++i) s += (i ? "/" : "") + std::to_string((v[i] + 2) / 5 * 5 % 360) + "°";
    return s;
  };
  std::string where;
  if (outward.size() + inward.size() > 8 || outward.size() + inward.size() == 0) {
    where = "spread over the whole circle, " + relation;
  } else {
    where = "at ";
    if (!outward.empty()) where += angles(outward) + " (outward)";
    if (!outward.empty() && !inward.empty()) where += " and ";
    if (!inward.empty()) where += angles(inward) + " (inward)";
    where += ", " + relation;
  }
  return where;
}

double threshold_unexplained(double noise_um) { return std::max(1.5 * noise_um, noise_um + 0.15); }

// The terms of a fitted model with their nonlinear parameters fixed at the
// values found, so that trying one more effect searches only that one.
std::vector<ModelTerm> frozen(const std::vector<ModelTerm>& terms, const FitResult& fit) {
  std::vector<ModelTerm> out = terms;
  for (auto& t : out)
    for (const auto& f : fit.effects)
      if (f.name == t.name && !find_effect(t.name)->nonlinear_param().empty()) t = {t.name, true, f.nonlinear};
  return out;
}

// Every effect not in the model, tried on top of it. The tries are
// independent (the extender is read-only), so they run on up to
// `threads` threads; each result has its own slot, so the ranking is the
// same whatever the number of threads.
std::vector<Suggestion> rank_suggestions(const FitContext& ctx, const std::vector<ModelTerm>& model_terms,
                                         const FitResult& base, int threads,
                                         const std::vector<NotIdentifiable>& hidden) {
  std::vector<Suggestion> out;
  ModelExtender extender(ctx, base);
  if (!extender.ready()) return out;
  std::vector<const Effect*> candidates;
  for (const auto& e : effect_library()) {
    if (std::any_of(model_terms.begin(), model_terms.end(), [&](const ModelTerm& t) { return t.name == e->name(); }))
      continue;
    if (!e->always_in_model() && !hidden_effect(hidden, e->name()) &&
        effect_in_plane(*e, {{ctx.test.axes[0], ctx.test.axes[1]}}))
      candidates.push_back(e.get());
  }
  // Longest first (so the threads finish together): by the time each effect
  // took in the last ranking of this process, else searched effects with more
  // columns first. The order changes only which thread tries an effect: each
  // result has its own slot, so the ranking is the same.
  static std::mutex cost_mutex;
  static std::map<std::string, double> last_cost_ms;
  std::vector<double> expected_ms(candidates.size());
  {
    std::lock_guard<std::mutex> lock(cost_mutex);
    for (std::size_t i = 0; i < candidates.size(); ++i) {
      auto it = last_cost_ms.find(candidates[i]->name());
      expected_ms[i] = it != last_cost_ms.end() ? it->second
                                                : (candidates[i]->nonlinear_param().empty() ? 0.1 : 1.0) *
                                                      candidates[i]->columns();
    }
  }
  std::vector<std::size_t> order(candidates.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return expected_ms[a] > expected_ms[b]; });
  std::vector<Suggestion> slot(candidates.size());
  std::vector<char> tried(candidates.size(), 0);
  std::vector<double> took_ms(candidates.size(), 0);
  std::atomic<std::size_t> next{0};
  auto work = [&] {
    for (std::size_t k = next++; k < order.size(); k = next++) {
      const std::size_t i = order[k];
      Suggestion& s = slot[i];
      const auto start = std::chrono::steady_clock::now();
      const bool added = extender.try_add({candidates[i]->name(), false, 0}, s.effect, s.residual_rms_um);
      took_ms[i] = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
      if (!added) continue;
      double d = base.residual_rms_um * base.residual_rms_um - s.residual_rms_um * s.residual_rms_um;
      s.explains_um = d > 0 ? std::sqrt(d) : 0;
      tried[i] = 1;
    }
  };
  std::vector<std::thread> helpers;
  for (int k = 1; k < threads; ++k) helpers.emplace_back(work);
  work();
  for (auto& h : helpers) h.join();
  {
    std::lock_guard<std::mutex> lock(cost_mutex);
    for (std::size_t i = 0; i < candidates.size(); ++i) last_cost_ms[candidates[i]->name()] = took_ms[i];
  }
  // A period longer than the axis's travel in the arc is no period on it.
  for (std::size_t i = 0; i < slot.size(); ++i) {
    const auto pitch = slot[i].effect.params.find("pitch_mm");
    if (tried[i] && !(pitch != slot[i].effect.params.end() && pitch_hidden(hidden, slot[i].effect.name, pitch->second)))
      out.push_back(slot[i]);
  }
  std::sort(out.begin(), out.end(),
            [](const Suggestion& a, const Suggestion& b) { return a.residual_rms_um < b.residual_rms_um; });
  return out;
}

// With `all`: drop, one at a time, the effect that explains least until every
// remaining one explains significantly more than noise.
std::vector<ModelTerm> prune_insignificant(const FitContext& ctx, std::vector<ModelTerm> terms, double noise_um,
                                           FitResult& fit, std::vector<std::string>& dropped) {
  const double min_explained_um = std::max(0.08, 0.3 * noise_um);
  fit = fit_model(ctx, terms);
  if (fit.status == FitStatus::ok) {
    // With the nonlinear values found held, each step is one linear problem.
    for (const std::string& name : eliminate_insignificant(ctx, fit, min_explained_um)) {
      dropped.push_back(name);
      terms.erase(std::remove_if(terms.begin(), terms.end(), [&](const ModelTerm& t) { return t.name == name; }),
                  terms.end());
    }
  }
  // Search the nonlinear parameters once more without the dropped effects
  // (the terms were never frozen, so a value the user gave stays fixed).
  fit = fit_model(ctx, terms);
  return terms;
}

}  // namespace

std::optional<double> fitted_value(const AnalysisResult& r, const std::string& effect) {
  for (const auto& e : r.fit.effects)
    if (e.name == effect) {
      const Effect* ef = find_effect(effect);
      return e.params.at(ef->params().front().name);
    }
  return std::nullopt;
}

bool analyze(const Trajectory& traj, const AnalysisOptions& options, AnalysisResult& out, std::string& error) {
  out = AnalysisResult{};
  out.machine = traj.header.machine;
  out.time_utc = traj.header.time;
  bool all = false;
  if (!parse_model_terms(options.effects, out.model_terms, all, error, &traj.axes)) {
    out.failure = AnalysisFailure::bad_model;
    return false;
  }
  out.user_listed_model = options.effects.find("default") == std::string::npos && !all;
  if (!find_circle_test(traj, out.test, error)) {
    out.failure = out.test.problem == TestProblem::incomplete ? AnalysisFailure::incomplete_test
                                                              : AnalysisFailure::not_a_circle_test;
    return false;
  }
  // What the arc cannot see is said, not fitted.
  out.not_identifiable = not_identifiable(out.test);
  out.model_terms.erase(std::remove_if(out.model_terms.begin(), out.model_terms.end(),
                                       [&](const ModelTerm& t) { return hidden_effect(out.not_identifiable, t.name); }),
                        out.model_terms.end());
  FitContext ctx{traj, out.test};
  const int threads = options.threads > 0 ? options.threads
                                          : static_cast<int>(std::clamp(std::thread::hardware_concurrency(), 1u, 4u));
  // ISO 230-4 and the paper's recognition need only the samples: they run on
  // a second thread while the model is fitted (both read out.test, which
  // nothing writes from here on). The future's destructor waits for it on
  // every return path.
  Iso230 iso;
  RecognitionResult recognition;
  auto independent = [&] {
    iso = iso230_4(out.test);
    std::string rec_error;  // the recognition is optional: no models, no result
    // The paper's features need every one of its 16 sectors of 22.5°. They
    // are taken in the plane's (first, second) coordinates, so the models
    // trained on XY machines answer for any plane by axis role.
    if (covers_every_sector(out.test.arc))
      recognition.present = recognize(traj, out.test, options.models_dir, recognition, rec_error);
  };
  std::future<void> independent_done;
  if (threads > 1)
    independent_done = std::async(std::launch::async, independent);
  else
    independent();
  out.noise_floor_um = estimate_noise_floor_um(out.test);
  {
    std::vector<ModelTerm> circle_terms;  // the catalogue's circle_term()s: centre and radius
    for (const auto& e : effect_library())
      if (e->circle_term()) circle_terms.push_back({e->name(), false, 0});
    FitResult circle = fit_model(ctx, circle_terms);
    out.measured_rms_um = circle.residual_rms_um;
  }
  if (all) {
    out.model_terms = prune_insignificant(ctx, out.model_terms, out.noise_floor_um, out.fit, out.dropped);
  } else {
    out.fit = fit_model(ctx, out.model_terms);
  }
  if (out.fit.status != FitStatus::ok) {
    error = std::string("fit failed: ") + fit_status_message(out.fit.status);
    out.failure = AnalysisFailure::fit_failed;
    return false;
  }
  add_term_significance(ctx, out.fit);
  add_uncertainties(ctx, out.fit);
  out.sectors = residual_by_sector(out.test, out.fit.residual_um);
  const double limit = threshold_unexplained(out.noise_floor_um);
  out.where = out.fit.residual_rms_um <= limit
                  ? "nowhere: the residual is at the noise floor"
                  : describe_residual(out.test, out.fit.residual_um, nullptr);
  if (options.suggestions) out.suggestions = rank_suggestions(ctx, out.model_terms, out.fit, threads, out.not_identifiable);

  // Unexplained: is the residual well above noise even after adding every
  // known effect that helps significantly?
  std::vector<ModelTerm> best_terms = out.model_terms;
  FitResult best = out.fit;
  std::vector<Suggestion> ranked = out.suggestions;
  std::vector<std::string> added;
  for (int step = 0; step < 4 && best.residual_rms_um > limit && !ranked.empty(); ++step) {
    const Suggestion& s = ranked.front();
    if (s.explains_um < std::max(0.1, 0.5 * out.noise_floor_um)) break;
    best_terms = frozen(best_terms, best);
    best_terms.push_back({s.effect.name, true, s.effect.nonlinear});
    added.push_back(s.effect.name);
    best = fit_model(ctx, best_terms);
    if (best.status != FitStatus::ok || best.residual_rms_um <= limit) break;  // explained: no need to rank again
    ranked = rank_suggestions(ctx, best_terms, best, threads, out.not_identifiable);
  }
  Unexplained& u = out.unexplained;
  if (best.status == FitStatus::ok && best.residual_rms_um > limit) {
    u.present = true;
    u.where = describe_residual(out.test, best.residual_um, &u.sectors);
    for (int k : u.sectors) u.sector_deg.push_back((k + 0.5) * 360.0 / kSectors);
    u.note = "residual " + fmt("%.2f", best.residual_rms_um) + " µm stays above the noise floor " +
             fmt("%.2f", out.noise_floor_um) + " µm" +
             (added.empty() ? std::string("") : " even with the best known effects added") +
             "; no known effect explains it: model fails " + u.where;
  } else if (!added.empty()) {
    u.note = "the residual is explained by known effects: add ";
    for (std::size_t i = 0; i < added.size(); ++i) u.note += (i ? ", " : "") + added[i];
  } else {
    u.note = "the residual is at the noise floor";
  }

  if (independent_done.valid()) independent_done.get();
  out.iso = iso;
  out.recognition = std::move(recognition);
  if (!covers_every_sector(out.test.arc))
    out.recognition_skipped =
        "the paper's features need all 16 sectors of 22.5 deg of the circle; this arc of " +
        fmt("%.1f", out.test.arc.arc_deg) + " deg covers " +
        std::to_string(sectors_covered(out.test.arc)) +
        " of them whole; the model's effects say what is there";

  // Verdict against the tolerances.
  Verdict& v = out.verdict;
  if (out.iso.G_bidirectional_um > options.tolerances.circularity_um)
    v.reasons.push_back("circularity " + fmt("%.1f", out.iso.G_bidirectional_um) + " µm exceeds " +
                        fmt("%.1f", options.tolerances.circularity_um) + " µm");
  if (options.tolerances.residual_rms_um >= 0 && out.fit.residual_rms_um > options.tolerances.residual_rms_um)
    v.reasons.push_back("model residual " + fmt("%.2f", out.fit.residual_rms_um) + " µm exceeds " +
                        fmt("%.2f", options.tolerances.residual_rms_um) + " µm");
  for (const auto& [name, limit_value] : options.tolerances.effect_max) {
    std::optional<double> val = fitted_value(out, name);
    if (val && std::fabs(*val) > limit_value)
      v.reasons.push_back(name + " " + fmt("%.2f", *val) + " exceeds " + fmt("%.2f", limit_value));
  }
  v.ok = v.reasons.empty();
  out.fit.design.reset();  // rows x columns: not needed by the result's readers
  return true;
}

// ---------------------------------------------------------------- output

namespace {

std::string num(double v) {
  if (!std::isfinite(v)) return "null";
  char b[32];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}

std::string quote(const std::string& s) {
  std::string o = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    if (static_cast<unsigned char>(c) < 0x20) {
      o += ' ';
      continue;
    }
    o += c;
  }
  return o + "\"";
}

std::string params_json(const std::string& effect, const std::map<std::string, double>& params) {
  std::string o = "{";
  bool first = true;
  if (const Effect* e = find_effect(effect))
    for (const auto& spec : e->params()) {
      auto it = params.find(spec.name);
      if (it == params.end()) continue;
      o += (first ? "" : ", ") + quote(spec.name) + ": " + num(it->second);
      first = false;
    }
  // Reported values beyond the parameters (the phase of a cyclic error, which
  // compensation needs) follow them; they are no parameters of --inject.
  const Effect* e = find_effect(effect);
  for (const auto& kv : params) {
    bool listed = false;
    if (e)
      for (const auto& spec : e->params()) listed = listed || spec.name == kv.first;
    if (listed) continue;
    o += (first ? "" : ", ") + quote(kv.first) + ": " + num(kv.second);
    first = false;
  }
  return o + "}";
}

// "8.0 ± 0.1 µm": the value to the decimal of its uncertainty's first
// significant digit; "(given)" for a value given with --effects (u 0),
// "± ?" where the fit cannot tell it (u NaN), two decimals when there is
// no uncertainty (u < 0).
std::string value_with_u(double v, double u, const std::string& unit) {
  char b[96];
  if (u < 0) {
    std::snprintf(b, sizeof b, "%.2f %s", v, unit.c_str());
  } else if (u == 0) {
    std::snprintf(b, sizeof b, "%.2f %s (given)", v, unit.c_str());
  } else if (!std::isfinite(u)) {
    std::snprintf(b, sizeof b, "%.2f ± ? %s", v, unit.c_str());
  } else {
    const int decimals = std::clamp(static_cast<int>(-std::floor(std::log10(u))), 0, 6);
    std::snprintf(b, sizeof b, "%.*f ± %.*f %s", decimals, v, decimals, u, unit.c_str());
  }
  return b;
}

}  // namespace

std::string json_number(double v) { return num(v); }
std::string json_string(const std::string& s) { return quote(s); }
std::string json_params(const std::string& effect, const std::map<std::string, double>& params) {
  return params_json(effect, params);
}
std::string text_value_with_u(double v, double u, const std::string& unit) { return value_with_u(v, u, unit); }

std::string to_json(const AnalysisResult& r) {
  std::ostringstream o;
  const CircleTest& t = r.test;
  o << "{\n  \"test\": {\"radius_mm\": " << num(t.radius_mm) << ", \"feed_mm_min\": " << num(t.feed_mm_min)
    << ", \"center_mm\": [" << num(t.center_x_mm) << ", " << num(t.center_y_mm) << "], \"runs\": [";
  for (std::size_t i = 0; i < t.runs.size(); ++i) o << (i ? ", " : "") << quote(direction_name(t.runs[i].direction));
  o << "], \"samples\": " << t.samples() << ", \"servo_period_s\": " << num(t.servo_period_s)
    << ", \"lag_ms\": " << num(t.lag_s * 1000) << ", \"plane\": " << quote(t.plane) << ", \"axes\": ["
    << quote(std::string(1, t.axes[0])) << ", " << quote(std::string(1, t.axes[1])) << "], \"start_deg\": "
    << num(t.arc.start_deg) << ", \"arc_deg\": " << num(t.arc.arc_deg)
    << ", \"partial\": " << (t.arc.partial ? "true" : "false") << ", \"note\": " << quote(t.arc.note);
  if (!r.machine.empty()) o << ", \"machine\": " << quote(r.machine);
  if (!r.time_utc.empty()) o << ", \"time\": " << quote(r.time_utc);
  o << "},\n";
  auto iso_run = [&](const IsoRun& x) {
    return "{\"G_um\": " + num(x.G_um) + ", \"F_max_um\": " + num(x.F_max_um) + ", \"F_min_um\": " + num(x.F_min_um) + "}";
  };
  o << "  \"iso230_4\": {\"ccw\": " << iso_run(r.iso.ccw) << ", \"cw\": " << iso_run(r.iso.cw)
    << ", \"G_bidirectional_um\": " << num(r.iso.G_bidirectional_um) << ", \"H_um\": " << num(r.iso.H_um)
    << ", \"partial\": " << (r.iso.partial ? "true" : "false") << "},\n";
  o << "  \"model\": {\"effects\": [";
  for (std::size_t i = 0; i < r.fit.effects.size(); ++i) {
    const FittedEffect& e = r.fit.effects[i];
    o << (i ? ",\n      " : "\n      ") << "{\"name\": " << quote(e.name) << ", \"params\": " << params_json(e.name, e.params);
    if (!e.params_u.empty()) o << ", \"params_u\": " << params_json(e.name, e.params_u);
    o << ", \"contribution_um\": " << num(e.contribution_um) << ", \"explains_um\": " << num(e.significance)
      << ", \"residual_without_um\": " << num(e.residual_without_um) << "}";
  }
  o << "],\n    \"measured_rms_um\": " << num(r.measured_rms_um) << ", \"residual_rms_um\": " << num(r.fit.residual_rms_um)
    << ", \"noise_floor_um\": " << num(r.noise_floor_um) << ", \"where\": " << quote(r.where);
  o << ",\n    \"residual_by_sector\": {\"start_deg\": 0, \"width_deg\": 22.5, \"ccw_rms_um\": [";
  for (int k = 0; k < kSectors; ++k) o << (k ? ", " : "") << num(r.sectors.ccw_rms_um[k]);
  o << "], \"cw_rms_um\": [";
  for (int k = 0; k < kSectors; ++k) o << (k ? ", " : "") << num(r.sectors.cw_rms_um[k]);
  o << "]}";
  o << ",\n    \"not_identifiable\": [";
  for (std::size_t i = 0; i < r.not_identifiable.size(); ++i) {
    const NotIdentifiable& n = r.not_identifiable[i];
    o << (i ? ",\n      " : "\n      ") << "{\"effect\": " << quote(n.effect) << ", \"reason\": " << quote(n.reason);
    if (n.pitch_limit_mm > 0) o << ", \"pitch_over_mm\": " << num(n.pitch_limit_mm);
    o << "}";
  }
  o << "]";
  if (!r.dropped.empty()) {
    o << ",\n    \"dropped_as_insignificant\": [";
    for (std::size_t i = 0; i < r.dropped.size(); ++i) o << (i ? ", " : "") << quote(r.dropped[i]);
    o << "]";
  }
  o << "},\n  \"suggestions\": [";
  for (std::size_t i = 0; i < r.suggestions.size(); ++i) {
    const Suggestion& s = r.suggestions[i];
    o << (i ? ",\n    " : "\n    ") << "{\"effect\": " << quote(s.effect.name) << ", \"params\": "
      << params_json(s.effect.name, s.effect.params) << ", \"residual_rms_um\": " << num(s.residual_rms_um)
      << ", \"explains_um\": " << num(s.explains_um) << "}";
  }
  o << "],\n  \"unexplained\": {\"present\": " << (r.unexplained.present ? "true" : "false") << ", \"sectors\": [";
  for (std::size_t i = 0; i < r.unexplained.sector_deg.size(); ++i) o << (i ? ", " : "") << num(r.unexplained.sector_deg[i]);
  o << "], \"where\": " << quote(r.unexplained.where) << ", \"note\": " << quote(r.unexplained.note) << "},\n";
  if (r.recognition.present) {
    const RecognitionResult& rec = r.recognition;
    o << "  \"recognition\": {\"features\": {\"ccw\": [";
    for (int k = 0; k < 32; ++k) o << (k ? ", " : "") << num(rec.features_ccw[k]);
    o << "], \"cw\": [";
    for (int k = 0; k < 32; ++k) o << (k ? ", " : "") << num(rec.features_cw[k]);
    o << "]}, \"svm\": {\"class\": " << quote(rec.svm_class)
      << ", \"confidence\": " << num(rec.svm_confidence)
      << ", \"nearest\": " << quote(rec.svm_nearest) << ", \"margin\": " << num(rec.svm_margin)
      << ", \"distance\": " << num(rec.svm_distance)
      << "}, \"rbf_confidence\": " << num(rec.rbf_confidence)
      << ", \"reject_below\": " << num(rec.reject_alpha) << ", \"rbf\": {";
    for (int k = 0; k < recognition::kClassCount; ++k)
      o << (k ? ", " : "") << quote(rec.classes[k]) << ": " << num(rec.rbf[k]);
    o << "}, \"detected\": [";
    for (std::size_t i = 0; i < rec.detected.size(); ++i) o << (i ? ", " : "") << quote(rec.detected[i]);
    o << "]},\n";
  }
  if (!r.recognition_skipped.empty()) o << "  \"recognition_skipped\": " << quote(r.recognition_skipped) << ",\n";
  if (r.fit.residual_um.size() == static_cast<Eigen::Index>(t.samples()) && t.samples() > 0) {
    // Per-degree means for panels that draw the polar plot themselves.
    Eigen::VectorXd measured = Eigen::Map<const Eigen::VectorXd>(t.radial_dev_um.data(), static_cast<Eigen::Index>(t.samples()));
    auto m = degree_bins(t, measured), f = degree_bins(t, r.fit.model_um), e = degree_bins(t, r.fit.residual_um);
    auto series = [&](const std::vector<double>& v) {
      std::string s = "[";
      for (int b = 0; b < 360; ++b) s += (b ? "," : "") + num(v[static_cast<std::size_t>(b)]);
      return s + "]";
    };
    o << "  \"trace\": {\"bin_deg\": 1, \"deg\": [";
    for (int b = 0; b < 360; ++b) o << (b ? "," : "") << b + 0.5;
    o << "],\n    \"ccw_measured_um\": " << series(m[0]) << ",\n    \"ccw_model_um\": " << series(f[0])
      << ",\n    \"ccw_residual_um\": " << series(e[0]) << ",\n    \"cw_measured_um\": " << series(m[1])
      << ",\n    \"cw_model_um\": " << series(f[1]) << ",\n    \"cw_residual_um\": " << series(e[1]) << "},\n";
  }
  const Fault verdict = verdict_fault(r.verdict.ok);  // the fault vocabulary (algo/faults.h)
  o << "  \"verdict\": {\"ok\": " << (r.verdict.ok ? "true" : "false") << ", \"fault_code\": " << code(verdict)
    << ", \"fault\": \"" << fault_name(verdict) << "\", \"reasons\": [";
  for (std::size_t i = 0; i < r.verdict.reasons.size(); ++i) o << (i ? ", " : "") << quote(r.verdict.reasons[i]);
  o << "]}\n}\n";
  return o.str();
}

std::string to_text(const AnalysisResult& r) {
  std::ostringstream o;
  char line[256];
  const CircleTest& t = r.test;
  std::snprintf(line, sizeof line,
                "circle test: R %.3f mm, F %.0f mm/min, centre (%c %.3f, %c %.3f) mm, %zu samples, lag %.1f ms\n",
                t.radius_mm, t.feed_mm_min, std::toupper(static_cast<unsigned char>(t.axes[0])), t.center_x_mm,
                std::toupper(static_cast<unsigned char>(t.axes[1])), t.center_y_mm, t.samples(), t.lag_s * 1000);
  o << line;
  if (t.arc.partial) {
    std::snprintf(line, sizeof line, "arc: %.0f° from %.0f° in %s (partial: the ISO 230-4 figures are over the arc)\n",
                  t.arc.arc_deg, t.arc.start_deg, t.plane.c_str());
    o << line;
  }
  if (!t.arc.note.empty()) o << "note: " << t.arc.note << "\n";
  for (const NotIdentifiable& n : r.not_identifiable) o << "not identifiable: " << n.effect << ": " << n.reason << "\n";
  std::snprintf(line, sizeof line,
                "ISO 230-4: G ccw %.2f µm, G cw %.2f µm, G bidirectional %.2f µm, H %.2f µm, F ccw %+.2f/%+.2f µm, F cw %+.2f/%+.2f µm\n\n",
                r.iso.ccw.G_um, r.iso.cw.G_um, r.iso.G_bidirectional_um, r.iso.H_um, r.iso.ccw.F_max_um,
                r.iso.ccw.F_min_um, r.iso.cw.F_max_um, r.iso.cw.F_min_um);
  o << line;
  o << "model                 value ± standard uncertainty                 contribution  residual without it\n";
  for (const FittedEffect& e : r.fit.effects) {
    std::string val;
    if (const Effect* ef = find_effect(e.name))
      for (const auto& spec : ef->params()) {
        auto it = e.params.find(spec.name);
        if (it == e.params.end()) continue;
        auto u = e.params_u.find(spec.name);
        val += (val.empty() ? "" : ", ") +
               value_with_u(it->second, u == e.params_u.end() ? -1.0 : u->second, spec.unit);
      }
    std::snprintf(line, sizeof line, "  %-20s %-44s %6.2f µm    %6.2f µm\n", e.name.c_str(), val.c_str(),
                  e.contribution_um, e.residual_without_um);
    o << line;
  }
  if (!r.dropped.empty()) {
    o << "  (left out as not significant:";
    for (const auto& d : r.dropped) o << " " << d;
    o << ")\n";
  }
  if (r.fit.effects.size() > 1 && r.user_listed_model) {
    const FittedEffect& last = r.fit.effects.back();
    std::snprintf(line, sizeof line, "\nbefore/after: without %s the residual is %.2f µm, with it %.2f µm\n",
                  last.name.c_str(), last.residual_without_um, r.fit.residual_rms_um);
    o << line;
  }
  std::snprintf(line, sizeof line, "\nmeasured RMS %.2f µm   residual RMS %.2f µm   noise floor %.2f µm\n",
                r.measured_rms_um, r.fit.residual_rms_um, r.noise_floor_um);
  o << line;
  o << "residual: " << (r.where.rfind("nowhere", 0) == 0 ? "" : "model fails ") << r.where << "\n";
  o << "residual RMS by sector (µm), CCW from +" << static_cast<char>(std::toupper(static_cast<unsigned char>(t.axes[0])))
    << " towards +" << static_cast<char>(std::toupper(static_cast<unsigned char>(t.axes[1]))) << ", 22.5° each:\n   deg ";
  for (int k = 0; k < kSectors; ++k) {
    std::snprintf(line, sizeof line, "%5.0f", k * 22.5);
    o << line;
  }
  o << "\n   ccw ";
  for (int k = 0; k < kSectors; ++k) {
    std::snprintf(line, sizeof line, "%5.2f", r.sectors.ccw_rms_um[k]);
    o << line;
  }
  o << "\n   cw  ";
  for (int k = 0; k < kSectors; ++k) {
    std::snprintf(line, sizeof line, "%5.2f", r.sectors.cw_rms_um[k]);
    o << line;
  }
  o << "\n";
  if (!r.suggestions.empty()) {
    o << "\nsuggestions (effects not in the model, best first):\n";
    for (std::size_t i = 0; i < r.suggestions.size() && i < 6; ++i) {
      const Suggestion& s = r.suggestions[i];
      const Effect* ef = find_effect(s.effect.name);
      const ParamSpec p0 = ef->params().front();
      std::snprintf(line, sizeof line, "  add %-20s %8.2f %-7s -> residual %.2f µm (explains %.2f µm)\n",
                    s.effect.name.c_str(), s.effect.params.at(p0.name), p0.unit.c_str(), s.residual_rms_um,
                    s.explains_um);
      o << line;
    }
  }
  o << "\n" << (r.unexplained.present ? "UNEXPLAINED: " : "") << r.unexplained.note << "\n";
  if (r.recognition.present) {
    const RecognitionResult& rec = r.recognition;
    if (rec.svm_class == "unknown")
      std::snprintf(
          line, sizeof line,
          "unknown (none of the five errors it knows; nearest %s, confidence %.3f < %.3f)",
          rec.svm_nearest.c_str(), rec.svm_confidence, rec.reject_alpha);
    else
      std::snprintf(line, sizeof line, "%s (confidence %.3f)", rec.svm_class.c_str(),
                    rec.svm_confidence);
    o << "recognition (paper): SVM says " << line << "; RBF";
    for (int k = 0; k < recognition::kClassCount; ++k) {
      std::snprintf(line, sizeof line, " %s %.2f", rec.classes[k].c_str(), r.recognition.rbf[k]);
      o << line;
    }
    if (rec.rbf_confidence < rec.reject_alpha) {
      std::snprintf(line, sizeof line,
                    "; RBF: unknown (far from its training data, confidence %.3f)",
                    rec.rbf_confidence);
      o << line;
    }
    o << "; detected: ";
    for (std::size_t i = 0; i < rec.detected.size(); ++i) o << (i ? "+" : "") << rec.detected[i];
    o << (rec.detected.empty() ? "none" : "") << "\n";
  }
  if (!r.recognition_skipped.empty()) o << "recognition (paper): not applied: " << r.recognition_skipped << "\n";
  o << "verdict: " << (r.verdict.ok ? "OK" : "NOT OK");
  for (const auto& s : r.verdict.reasons) o << "; " << s;
  o << "\n";
  return o.str();
}

}  // namespace circdiag

// The physical effect library: each effect knows how it shapes the radial
// deviation of both runs (its signature) as columns of a linear
// least-squares design, with at most one nonlinear parameter found by a
// small search. A new effect is one file in algo/effects/ plus one line in
// algo/effects/all_effects.def.
#pragma once
#include <Eigen/Dense>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "circle_test.h"
#include "trajectory.h"

namespace circdiag {

struct ParamSpec {
  std::string name;       // e.g. "um", "pitch_mm"
  std::string unit;       // e.g. "µm", "mm"
  double default_value;   // used by the simulator when not injected
};

// Effect parameters by effect name, then parameter name (e.g. backlash_x.um).
using EffectValues = std::map<std::string, std::map<std::string, double>>;

// What every effect may look at when it builds its columns.
struct FitContext {
  const Trajectory& traj;
  const CircleTest& test;
};

class Effect {
 public:
  virtual ~Effect() = default;
  virtual std::string name() const = 0;
  // Parameters in DESIGN.md order; the first is the size that is reported.
  virtual std::vector<ParamSpec> params() const = 0;
  virtual std::string meaning() const = 0;
  // Number of linear coefficients (columns of the design matrix).
  virtual int columns() const = 0;

  // The nonlinear parameter (a name from params()), or "" when the effect is
  // linear. Its value is found by a search over `search_grid`, or is given.
  virtual std::string nonlinear_param() const { return ""; }
  virtual std::vector<double> search_grid(const FitContext&) const { return {}; }
  // Candidates for the search given the residual of the rest of the model;
  // by default the fixed grid. (A vibration looks at the residual's spectrum.)
  virtual std::vector<double> candidates(const FitContext& ctx, const Eigen::VectorXd& residual_um) const {
    (void)residual_um;
    return search_grid(ctx);
  }
  // The widest spacing of rows (seconds) at which this effect's signature
  // for `nonlinear` is still resolved, so that a search may score its
  // candidates on every s-th row of a fast servo's capture (the value found
  // is then fitted on every row). 0, the default: every row is needed.
  virtual double coarsest_row_spacing_s(const FitContext& ctx, double nonlinear) const {
    (void)ctx;
    (void)nonlinear;
    return 0;
  }
  // True when the shape depends on the effect's own size (a deadband): the
  // fit then iterates with `nonlinear` set to the last fitted size.
  virtual bool shape_depends_on_size() const { return false; }

  // Fills cols (test.samples() rows x columns()) with the signature for the
  // given nonlinear value. Allocates nothing.
  virtual void design(const FitContext& ctx, double nonlinear, Eigen::Ref<Eigen::MatrixXd> cols) const = 0;

  // Reported parameters from the fitted coefficients (sizes in DESIGN units).
  virtual std::map<std::string, double> report(const Eigen::Ref<const Eigen::VectorXd>& coef,
                                               double nonlinear) const = 0;
};

// All registered effects, in report order (see algo/effects/all_effects.def).
const std::vector<std::unique_ptr<Effect>>& effect_library();
const Effect* find_effect(const std::string& name);
std::vector<std::string> effect_names();

// Parses `name=value,name.param=value` against the library. Returns false
// with a one-line message on an unknown effect or parameter or a bad number.
bool parse_effect_values(const std::string& text, EffectValues& out, std::string& error);

// A message that quotes what a user typed as one printable line: control
// characters (a newline, NUL, ...) shown as \n, \t, \r or \xNN, and at
// most `max_chars` characters (then "...").
std::string printable_message(const std::string& message, std::size_t max_chars = 300);

// The value of `effect.param`, or its default when absent.
double effect_value(const EffectValues& values, const std::string& effect, const std::string& param);

}  // namespace circdiag

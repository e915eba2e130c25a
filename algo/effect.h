// The physical effect library: each effect knows how it shapes the radial
// deviation of both runs (its signature) as columns of a linear
// least-squares design, with at most one nonlinear parameter found by a
// small search. Each effect also states everything else the system needs
// to know about it (the catalogue: `circdiag effects [--json]`): which
// measurement sources see it, whether it is in the default model, its
// remedy, how the simulated machine injects it. A new effect is one file
// in algo/effects/ plus one line in algo/effects/all_effects.def
// (docs/adding-an-effect.md).
#pragma once
#include <Eigen/Dense>
#include <array>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "circle_test.h"
#include "trajectory.h"

namespace circdiag {

struct RemedyContext;  // algo/remedy.h

// The axes of a test's plane, first and second (DESIGN.md "Planes, arcs and
// traces"): {'x','y'} XY, {'z','x'} ZX, {'y','z'} YZ.
using PlaneAxes = std::array<char, 2>;
constexpr PlaneAxes kPlaneXY{{'x', 'y'}};

// The measurement sources of DESIGN.md ("What is measured"), as bits.
enum Source : unsigned {
  kJointFeedback = 1,  // the motor's encoder of a semi-closed loop: sees the servo only
  kLinearScale = 2,    // a scale on the axis: also the drive train (backlash, screw, scale)
  kInstrument = 4,     // a ballbar, a grid encoder: also the geometry between the axes
};
constexpr unsigned kServoSources = kJointFeedback | kLinearScale | kInstrument;
constexpr unsigned kAxisSources = kLinearScale | kInstrument;
constexpr unsigned kGeometrySources = kInstrument;
// Source names as [CIRCDIAG]MEASURED_BY spells them, in bit order.
const std::vector<std::string>& source_names();

// How the simulated machine (component/axis_error_sim.comp, instances
// aes-x, aes-y and aes-z, set by hal/sim/run-circle-test) shows an effect in
// a test in one plane (Effect::sim_pins): the pin
// gets `scale * value` of the parameter added to the run's base value of
// that pin (0, or --lag-ms for lag-ms); with no parameter it is set to
// `scale` (a fixed phase).
struct SimPin {
  std::string pin;    // e.g. "aes-x.backlash-um"
  std::string param;  // the effect's parameter, "" for a constant
  double scale = 1;
  bool magnitude = false;  // the pin takes |value| (a gap has no sign)
  bool positive = false;   // the parameter must be > 0 to be simulated
};

// A plausible range for a parameter that compensate turns into machine
// values (checked when a result is read, algo/compensation.cc).
struct ParamLimit {
  std::string param;
  double lo, hi;
  bool required;     // the result must have it
  std::string what;  // what it measures, for the message ("um of lost motion")
};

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
  // The model's values as the fit has them so far (report()'s parameters by
  // effect name), for an effect whose shape reads another's (shape_reads():
  // a deadband behind a friction spike). Null: every effect alone.
  const EffectValues* fitted = nullptr;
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
  // The effects (names of the test's plane) whose fitted values its shape
  // reads from FitContext::fitted: the fit designs it again when they move.
  // Empty (the default): its shape is its own.
  virtual std::vector<std::string> shape_reads() const { return {}; }

  // Fills cols (test.samples() rows x columns()) with the signature for the
  // given nonlinear value. Allocates nothing.
  virtual void design(const FitContext& ctx, double nonlinear, Eigen::Ref<Eigen::MatrixXd> cols) const = 0;

  // Reported parameters from the fitted coefficients (sizes in DESIGN units).
  virtual std::map<std::string, double> report(const Eigen::Ref<const Eigen::VectorXd>& coef,
                                               double nonlinear) const = 0;
  // The reported parameters of a fit of `test`, whose deviation is taken
  // about the centre the test measured, as parameters of the test as run:
  // the centre's offset adds the measured centre's offset back (algo/fit.cc,
  // algo/series.cc). By default unchanged.
  virtual void about_commanded_centre(const CircleTest& test, std::map<std::string, double>& params) const {
    (void)test;
    (void)params;
  }
  // The part of the radial deviation at a row's measured angle (cos, sin of
  // the feedback's angle) that the polar plot takes away, from the reported
  // parameters: the set-up's centre offset (the plot shows the shape, as a
  // ballbar plot does, algo/plot.cc). 0, the default: the plot shows it.
  virtual double plot_offset_um(const std::map<std::string, double>& params, double cos_fb, double sin_fb) const {
    (void)params;
    (void)cos_fb;
    (void)sin_fb;
    return 0;
  }

  // ---- The catalogue (`circdiag effects`): what the rest of the system reads.
  // The axis of an axis effect (0 X, 1 Y, 2 Z), -1 for an effect of the plane.
  // design() sees it at its slot in the test's plane (effect_util.h slot_of).
  virtual int axis() const { return -1; }
  // The measurement sources that see it (Source bits).
  virtual unsigned seen_by() const = 0;
  // In the model `default` (algo/fit.cc, the panel's check boxes).
  virtual bool in_default_model() const { return false; }
  // In every model (the fit adds it, and never drops it as insignificant;
  // the set-up, not a machine error).
  virtual bool always_in_model() const { return false; }
  // The circle's own terms (centre, radius): how the test circle lies, fitted
  // with every model; not an error a recognition class or report names.
  virtual bool circle_term() const { return false; }
  // A term of one test that a series never shares between tests (the set-up,
  // the test's own radius, drift, vibration), algo/series.cc.
  virtual bool per_test() const { return false; }
  // The difference of the lags of the plane's first and second axis: a
  // series shares one lag per axis between its tests, of any plane
  // (algo/series.cc, sharing axis_lag).
  virtual bool axis_lag_difference() const { return false; }
  // The error class of the paper's recognition (algo/recognition/) it is
  // one of: "backlash", "reversal_spike", "cyclic_x", "cyclic_y",
  // "scale_mismatch"; "" for none. The classes' training machines get the
  // effects of their class (algo/recognition/machines.cc).
  virtual std::string recognition_class() const { return ""; }
  // Its part in the recognition's "unknown" machines, an error outside the
  // five classes that the recognition must call "unknown" (the sample
  // machines of algo/recognition/evaluation.cc): the name the samples give
  // it ("straightness_x", the paper's sample 5's bow of X; "lateral_play",
  // the play of X and Y together; "vibration"); "" (the default) for none.
  virtual std::string unknown_role() const { return ""; }
  // As a background of the recognition's training machines (a real "clean"
  // machine is not clean, algo/recognition/machines.cc): the parameter that
  // carries it, "" (the default) when it is never drawn as one. An axis
  // effect is drawn once for its kind, on one axis of the plane XY.
  virtual std::string background_param() const { return ""; }
  // The value of background_param() that shows as a radial amplitude of
  // `amplitude_um` on a test of radius `radius_mm` at `feed_mm_min`
  // (squareness 2000 A/R µrad, servo_mismatch 2 A/v ms, ...), positive.
  virtual double background_value(double amplitude_um, double radius_mm, double feed_mm_min) const {
    (void)radius_mm;
    (void)feed_mm_min;
    return amplitude_um;
  }
  // Whether the training machine draws its sign (else it is positive: a gap).
  virtual bool background_signed() const { return true; }
  // Why a trace without the command (the measured positions only, or the
  // radial deviation only: an instrument's) cannot show it, as the end of
  // a sentence ("the servo lag behind the command cannot be timed"); ""
  // (the default): such a trace shows it (algo/arc_coverage.cc).
  virtual std::string needs_command() const { return ""; }
  // One line for the docs: how it shapes the polar plot.
  virtual std::string signature() const = 0;
  // What it suggests when a series' tests disagree on its shared value
  // beyond their uncertainties (algo/series.cc's inconsistencies): the tests
  // ran at different feeds (`feeds`) and/or over different places (`places`:
  // plane, height, stretch of travel; `where` says so in words, "" without).
  // "" (the default): the series says the general reason.
  virtual std::string disagreement_hint(bool feeds, bool places, const std::string& where) const {
    (void)feeds;
    (void)places;
    (void)where;
    return "";
  }
  // The simulated machine's pins for it in a test in the plane with these
  // axes: an effect of the plane on the instances of the plane's first and
  // second axis (squareness in ZX on aes-z), an axis effect on its axis's
  // (a bow across the axis on the plane's other axis). Empty in every plane:
  // the simulator cannot inject it (then `sim_note()` may say why); empty in
  // one plane only: the effect does not show in a test there (Z's bow in XY).
  virtual std::vector<SimPin> sim_pins(const PlaneAxes& axes) const {
    (void)axes;
    return {};
  }
  virtual std::string sim_note() const { return ""; }
  // In the ideal-machine model behind compensate's expected gain (the
  // set-up and the drift are not machine errors a compensation removes).
  virtual bool in_machine_model() const { return true; }
  // Bounds its parameters to what that model can simulate (lag_ms the base lag).
  virtual void bound_for_model(std::map<std::string, double>& params, double lag_ms) const {
    (void)params;
    (void)lag_ms;
  }
  // Plausible ranges of what compensate reads of it.
  virtual std::vector<ParamLimit> limits() const { return {}; }
  // What follows from its fitted value: a compensation (a change to the
  // plan's joints) or advice (ctx.proposal.reason). algo/remedy.h.
  virtual void remedy(RemedyContext& ctx) const;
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

// An effect of a test in the plane with these axes: an effect of the plane
// (scale_mismatch, squareness, ... between its first and second axis), or
// an axis effect whose axis is one of them. Any other effect is no
// candidate at all in that plane (not in `default`, `all`, the suggestions,
// sees/blind_to; naming it is refused).
bool effect_in_plane(const Effect& effect, const PlaneAxes& axes);
// The library's effects of that plane, in report order.
std::vector<std::string> effect_names_in_plane(const PlaneAxes& axes);
// The one-line refusal of an effect not of that plane.
std::string not_in_plane_message(const std::string& effect, const PlaneAxes& axes);

// The names of the effects in the model `default` (of a test in `axes`'s plane), in report order.
std::vector<std::string> default_model_names(const PlaneAxes& axes = kPlaneXY);
// The effects a source (MEASURED_BY) sees and is blind to, in report order
// (of a test in `axes`'s plane).
void effects_seen_by(const std::string& source, std::vector<std::string>& sees, std::vector<std::string>& blind,
                     const PlaneAxes& axes = kPlaneXY);

// The name of circle_diag's HAL pin of one effect parameter, after the
// instance's prefix: the names with '_' -> '-', and the unit added when
// the parameter's name is not one (backlash_x.um -> backlash-x-um,
// center.x -> center-x-um, drift.x -> drift-x-um-min).
std::string param_pin_name(const std::string& effect, const ParamSpec& param);

// The catalogue as `circdiag effects` prints it: a table for people, JSON
// for programs (the panel, the sim runner), Markdown for docs/.
std::string catalogue_text();
std::string catalogue_json();
std::string catalogue_markdown();

// The value of `effect.param`, or its default when absent.
double effect_value(const EffectValues& values, const std::string& effect, const std::string& param);

}  // namespace circdiag

// circdiag image: the paper's image path (algo/recognition/image.cc). Built as
// a plug-in (cli/image_plugin.h) so that only this verb loads OpenCV's
// imgcodecs and ximgproc and the ~125 libraries they need. Exit 0 on success,
// 2 on bad input with one line on stderr, 1 on an internal error.
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "args.h"
#include "circle_test.h"
#include "file_safety.h"
#include "image_plugin.h"
#include "recognition/image.h"
#include "recognition/recognize.h"
#include "recognition_common.h"
#include "trajectory.h"

namespace circdiag::cli {

namespace {

using namespace circdiag::recognition;
using namespace recognition_verbs;

bool write_png(const std::string& path, const cv::Mat& img, std::string& error) {
  std::vector<unsigned char> buf;
  try {
    if (!cv::imencode(".png", img, buf)) {
      error = "cannot encode the picture";
      return false;
    }
  } catch (const cv::Exception& e) {
    error = std::string("cannot encode the picture: ") + e.what();
    return false;
  }
  return write_file_atomic(path, std::string(buf.begin(), buf.end()), error);
}

// The corners and the centre drawn over a picture, for --render with a picture.
cv::Mat corner_overlay(const cv::Mat& picture, const ImageTrace& trace, const FeatureDetail& d) {
  cv::Mat img;
  if (picture.channels() == 3)
    img = picture.clone();
  else
    cv::cvtColor(picture, img, picture.channels() == 4 ? cv::COLOR_BGRA2BGR : cv::COLOR_GRAY2BGR);
  img = img * 0.4 + cv::Scalar(153, 153, 153);
  for (std::size_t i = 0; i < trace.skeleton.size() && i < d.is_corner.size(); ++i) {
    cv::Point p(static_cast<int>(trace.skeleton[i].x), static_cast<int>(trace.skeleton[i].y));
    img.at<cv::Vec3b>(p) = d.is_corner[i] ? cv::Vec3b(0, 160, 0) : cv::Vec3b(0, 0, 0);
  }
  cv::circle(img, {static_cast<int>(trace.centre.x), static_cast<int>(trace.centre.y)}, 4,
             cv::Scalar(0, 160, 0), 2);
  return img;
}

}  // namespace

// ---- image ----------------------------------------------------------------------------

int cmd_image_in_plugin(const std::vector<std::string>& raw) {
  const std::string verb = "image";
  ImageCommand c;
  std::string error;
  if (!parse_image(raw, c, error)) return bad(verb, error);
  const std::string& input = c.input;
  const std::string model_dir = c.models.empty() ? default_model_dir() : c.models;
  const std::string& render_path = c.render_path;
  TraceColour colour = TraceColour::automatic;
  parse_trace_colour(c.trace, colour);
  if (!check_outputs({render_path}, {input}, error)) return bad(verb, error);

  if (!c.picture) {
    // A trajectory: draw its error circle, read the drawing back, compare paths.
    Trajectory traj;
    CircleTest test;
    if (!load_trajectory(input, traj, error)) return bad(verb, error);
    if (!find_circle_test(traj, test, error)) return bad(verb, error);
    RenderedCircle rc;
    if (!render_error_circle(test, rc, error)) return bad(verb, error);
    out("error circle of %s: %s\n", input.c_str(), rc.caption.c_str());
    out("  the trace fills R0 %g px +- %g px; deviation magnified x%.0f (%.4g um per px)\n",
        display_geometry().nominal_radius_px, display_geometry().band_px, rc.magnification,
        rc.um_per_px);
    if (!render_path.empty()) {
      if (!write_png(render_path, rc.image, error)) return bad(verb, error);
      out("  wrote %s\n", render_path.c_str());
    }
    RunFeatures samples;
    if (!features_from_test(test, samples, error)) return bad(verb, error);
    FeatureVector cw_image{};
    for (TraceColour c : {TraceColour::red, TraceColour::blue}) {
      ImageTrace it;
      FeatureVector f;
      if (!read_trace(rc.image, c, it, error) ||
          !features_from_image(it, rc.um_per_px, feature_settings(), f, nullptr, error))
        return internal(verb, error);
      const FeatureVector& s = c == TraceColour::red ? samples.cw : samples.ccw;
      FeatureAgreement ag = compare_features(f, s);
      out("  %s run: image path vs sample path: max |dR_i| %.4f, max |dcnt(i)| %.4f\n",
          c == TraceColour::red ? "cw " : "ccw", ag.max_radius_diff, ag.max_count_diff);
      if (c == TraceColour::red) cw_image = f;
    }
    print_feature_matrix("cw run, sample path:", samples.cw, nullptr);
    Models models;
    if (!load_models(model_dir, models, error)) return bad(verb, error);
    print_recognition(models, samples.cw, &samples,
                      class_names_in_plane({{test.axes[0], test.axes[1]}}));
    return 0;
  }

  const double radius_mm = c.radius_mm, um_per_px = c.um_per_px;
  cv::Mat picture;
  if (!load_picture(input, picture, error)) return bad(verb, error);
  ImageTrace trace;
  if (!read_trace(picture, colour, trace, error)) return bad(verb, error);
  FeatureVector f;
  FeatureDetail d;
  if (!features_from_image(trace, um_per_px, feature_settings(), f, &d, error))
    return bad(verb, error);
  double geometry_px_per_um = trace.mean_radius_px / (radius_mm * 1000.0);
  out("picture %s: %s trace, %zu skeleton points, centre (%.1f, %.1f) px, mean radius %.1f px\n",
      input.c_str(), trace_colour_name(trace.colour), trace.skeleton.size(), trace.centre.x,
      trace.centre.y, trace.mean_radius_px);
  out("  deviation scale %.4g um/px: magnification x%.0f of the %g mm circle\n", um_per_px,
      (1.0 / um_per_px) / geometry_px_per_um, radius_mm);
  if (!render_path.empty()) {
    // The corners over the picture, at the picture's own geometry.
    if (!write_png(render_path, corner_overlay(picture, trace, d), error)) return bad(verb, error);
    out("  wrote %s (skeleton black, corners green)\n", render_path.c_str());
  }
  print_feature_matrix("features (image path, mapped onto the canonical display):", f, &d);
  Models models;
  if (!load_models(model_dir, models, error)) return bad(verb, error);
  print_recognition(models, f);
  return 0;
}

}  // namespace circdiag::cli

extern "C" int circdiag_image_verb(const std::vector<std::string>* args) {
  return circdiag::cli::cmd_image_in_plugin(*args);
}

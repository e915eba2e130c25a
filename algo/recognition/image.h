// The error circle as a picture: drawn from a trajectory the way a CNC's
// circle test shows it, and read back from any picture (a screenshot of a
// Siemens 840D circularity test, a ballbar plot, our own drawing) with the
// paper's pre-processing: denoise, keep one trace, binarise, skeletonise
// (cv::ximgproc::thinning), points Z_i and centre C.
#pragma once
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "features.h"

namespace circdiag::recognition {

// Colours of the drawing (BGR): CW red, CCW blue, where both runs cover the
// same pixel magenta; the nominal circle light grey, text dark grey.
struct RenderedCircle {
  cv::Mat image;             // CV_8UC3, display_geometry().image_px square
  double px_per_um = 0;      // radial scale of the deviation
  double um_per_px = 0;      // its inverse: what `circdiag image --scale` takes
  double magnification = 0;  // deviation scale over the scale of the circle itself
  double radius_mm = 0;
  std::string caption;       // the line written on the picture
};

// Draws the runs' traces about the nominal circle with one magnification:
// the largest deviation of the runs reaches the band (display_geometry()).
bool render_traces(const std::vector<ErrorTrace>& traces, double radius_mm, RenderedCircle& out, std::string& error);
// Both runs of a test.
bool render_error_circle(const CircleTest& test, RenderedCircle& out, std::string& error);

enum class TraceColour { automatic, red, blue, dark };
bool parse_trace_colour(const std::string& text, TraceColour& out);
const char* trace_colour_name(TraceColour c);

// A picture from the bytes of an image file (PNG, JPEG, BMP, ... what
// OpenCV's imgcodecs decodes), as `circdiag image` reads it: any channel
// count, 16-bit scaled to 8-bit. Returns false with one line on bytes that
// are no picture.
bool decode_picture(const std::string& bytes, cv::Mat& out, std::string& error);
// Refuses, before decoding: a PNG that is truncated or damaged (chunks,
// checksums, IEND; libpng never sees it), a JPEG without its end marker, a
// picture of more than max_picture_pixels() (algo/file_safety.h) by its
// header.
//
// The size in a PNG's or JPEG's header (0 x 0 for other formats); false
// with one line for a truncated or damaged PNG or JPEG.
bool picture_size(const std::string& bytes, std::uint64_t& width, std::uint64_t& height,
                  std::string& error);
// Half the thickest trace read_trace thins (px): a thicker one is a filled
// area, whose thinning would take minutes (its cost is the trace's box
// times this half thickness); refused with one line.
constexpr double kMaxTraceHalfThicknessPx = 40;
// Same, from a file (a regular file within max_input_bytes()). The
// decoders' own lines on standard error (libpng, libjpeg, OpenCV) are
// silenced during the decode: the one line is circdiag's.
bool load_picture(const std::string& path, cv::Mat& out, std::string& error);

// A trace found in a picture.
struct ImageTrace {
  TraceColour colour = TraceColour::automatic;  // the one used
  std::vector<Point2> skeleton;  // Z_i, image pixels
  Point2 centre;                 // C
  double mean_radius_px = 0;
  cv::Mat mask, skeleton_image;  // binarised trace, its skeleton (CV_8U, 0/255)
};

// The paper's pre-processing. `colour` picks the trace: red = CW and blue =
// CCW in our drawings (magenta counts for both), dark = a dark trace on a
// light background; automatic = red if present, else blue, else dark.
bool read_trace(const cv::Mat& bgr, TraceColour colour, ImageTrace& out, std::string& error);

// The 32 features of a trace read from a picture whose radial deviation
// scale is `um_per_px`: the skeleton is mapped onto the canonical display
// (same magnification rule as the sample path) and its pixels are the Z_i.
bool features_from_image(const ImageTrace& trace, double um_per_px, const FeatureSettings& settings,
                         FeatureVector& out, FeatureDetail* detail, std::string& error);

// How far two feature vectors are apart: largest |ΔR_i| and largest |Δcnt(i)|.
struct FeatureAgreement {
  double max_radius_diff = 0, max_count_diff = 0;
};
FeatureAgreement compare_features(const FeatureVector& a, const FeatureVector& b);

}  // namespace circdiag::recognition

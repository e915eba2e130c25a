// Fuzz entry point: the picture path of `circdiag image shot.png`: decode
// (decode_picture, OpenCV imgcodecs) -> trace selection, binarisation,
// skeleton (read_trace) -> the 32 features (features_from_image).
// The first byte picks how the rest is read: even = the bytes of an image
// file (PNG, ...); odd = raw pixels (width, height, channels from the next
// bytes, at most 256x256), which reaches the skeleton and feature code
// without the decoder's checksums in the way.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <opencv2/core.hpp>
#include <string>

#include "fuzz_check.h"
#include "recognition/image.h"

using namespace circdiag;
using namespace circdiag::recognition;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  std::string error;
  cv::Mat picture;
  if ((data[0] & 1) == 0) {
    const std::string bytes(reinterpret_cast<const char*>(data + 1), size - 1);
    if (!decode_picture(bytes, picture, error)) {
      fuzz::check_error_line(error, "decode_picture");
      return 0;
    }
    fuzz::check(!picture.empty() && picture.depth() == CV_8U, "a decoded picture is 8-bit");
  } else {
    if (size < 4) return 0;
    const int width = 32 + data[1], height = 32 + data[2];
    const int channels = 1 + data[3] % 4;
    picture = cv::Mat(height, width, CV_8UC(channels), cv::Scalar::all(255));
    const std::size_t n = std::min(size - 4, picture.total() * picture.elemSize());
    std::memcpy(picture.data, data + 4, n);
  }
  // The colour selection is the user's --trace; try each.
  for (TraceColour colour : {TraceColour::automatic, TraceColour::red, TraceColour::blue, TraceColour::dark}) {
    ImageTrace trace;
    error.clear();
    if (!read_trace(picture, colour, trace, error)) {
      fuzz::check_error_line(error, "read_trace");
      continue;
    }
    fuzz::check(!trace.skeleton.empty() && std::isfinite(trace.centre.x) && std::isfinite(trace.centre.y) &&
                    std::isfinite(trace.mean_radius_px),
                "a trace read has skeleton points and a finite centre");
    FeatureVector f;
    FeatureDetail detail;
    error.clear();
    if (!features_from_image(trace, 0.5, feature_settings(), f, &detail, error)) {
      fuzz::check_error_line(error, "features_from_image");
      continue;
    }
    for (double v : f) fuzz::check(std::isfinite(v), "features are finite");
  }
  return 0;
}

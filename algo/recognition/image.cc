#include "image.h"

#include <fcntl.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/ximgproc.hpp>

#include "../file_safety.h"
#include "../trajectory.h"

namespace circdiag::recognition {

namespace {
constexpr int kSubpixelShift = 4;  // cv::polylines fixed-point bits
constexpr int kMinTracePixels = 200;

std::vector<cv::Point> to_fixed(const std::vector<Point2>& pts) {
  std::vector<cv::Point> out;
  out.reserve(pts.size());
  const double s = 1 << kSubpixelShift;
  for (const Point2& p : pts) out.emplace_back(static_cast<int>(std::lround(p.x * s)), static_cast<int>(std::lround(p.y * s)));
  return out;
}
}  // namespace

bool render_traces(const std::vector<ErrorTrace>& traces, double radius_mm, RenderedCircle& out, std::string& error) {
  out = RenderedCircle{};
  if (traces.empty() || !(radius_mm > 0)) {
    error = "nothing to draw";
    return false;
  }
  const DisplayGeometry& g = display_geometry();
  double max_abs = 0;
  for (const ErrorTrace& t : traces) max_abs = std::max(max_abs, t.max_abs_deviation_um);
  out.px_per_um = canonical_px_per_um(max_abs);
  out.um_per_px = 1.0 / out.px_per_um;
  out.radius_mm = radius_mm;
  out.magnification = out.px_per_um / (g.nominal_radius_px / (radius_mm * 1000.0));

  cv::Mat img(g.image_px, g.image_px, CV_8UC3, cv::Scalar(255, 255, 255));
  const cv::Point centre(static_cast<int>(g.center_px), static_cast<int>(g.center_px));
  cv::line(img, {0, centre.y}, {g.image_px - 1, centre.y}, cv::Scalar(225, 225, 225), 1);
  cv::line(img, {centre.x, 0}, {centre.x, g.image_px - 1}, cv::Scalar(225, 225, 225), 1);
  cv::circle(img, centre, static_cast<int>(g.nominal_radius_px), cv::Scalar(190, 190, 190), 1, cv::LINE_AA);

  // Each run in its own mask, then composed so that shared pixels show both.
  cv::Mat ccw_mask = cv::Mat::zeros(img.size(), CV_8U), cw_mask = cv::Mat::zeros(img.size(), CV_8U);
  for (const ErrorTrace& t : traces) {
    std::vector<std::vector<cv::Point>> poly{to_fixed(display_polyline(t, out.px_per_um))};
    cv::polylines(t.direction == Direction::cw ? cw_mask : ccw_mask, poly, true, cv::Scalar(255), 2, cv::LINE_8,
                  kSubpixelShift);
  }
  img.setTo(cv::Scalar(255, 0, 0), ccw_mask);
  img.setTo(cv::Scalar(0, 0, 255), cw_mask);
  cv::Mat both;
  cv::bitwise_and(ccw_mask, cw_mask, both);
  img.setTo(cv::Scalar(255, 0, 255), both);

  char caption[200];
  std::snprintf(caption, sizeof caption, "R %.4g mm   deviation x%.0f (%.4g um/px)   red CW (G2), blue CCW (G3)",
                radius_mm, out.magnification, out.um_per_px);
  out.caption = caption;
  cv::putText(img, caption, {8, 18}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(60, 60, 60), 1, cv::LINE_AA);
  out.image = img;
  return true;
}

bool render_error_circle(const CircleTest& test, RenderedCircle& out, std::string& error) {
  std::vector<ErrorTrace> traces;
  for (Direction d : {Direction::ccw, Direction::cw}) {
    int r = find_run(test, d);
    if (r < 0) continue;
    ErrorTrace t;
    if (!trace_from_run(test, static_cast<std::size_t>(r), t, error)) return false;
    traces.push_back(std::move(t));
  }
  if (traces.empty()) {
    error = "the circle test has no run to draw";
    return false;
  }
  return render_traces(traces, test.radius_mm, out, error);
}

bool parse_trace_colour(const std::string& text, TraceColour& out) {
  if (text == "auto") out = TraceColour::automatic;
  else if (text == "red" || text == "cw") out = TraceColour::red;
  else if (text == "blue" || text == "ccw") out = TraceColour::blue;
  else if (text == "dark") out = TraceColour::dark;
  else return false;
  return true;
}

const char* trace_colour_name(TraceColour c) {
  switch (c) {
    case TraceColour::red: return "red";
    case TraceColour::blue: return "blue";
    case TraceColour::dark: return "dark";
    default: return "auto";
  }
}

namespace {

std::uint32_t be32(const unsigned char* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) |
         p[3];
}

// A PNG's structure before libpng sees it (libpng would print its own
// line for a truncated or damaged file): signature, IHDR first, every
// chunk whole with its CRC right, IEND at the end. Sets the size.
bool check_png(const std::string& bytes, std::uint64_t& width, std::uint64_t& height,
               std::string& error) {
  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data());
  const std::size_t n = bytes.size();
  std::size_t at = 8;
  bool first = true;
  while (true) {
    if (at + 12 > n) {
      error = "a truncated PNG (it ends before its IEND chunk)";
      return false;
    }
    const std::uint32_t len = be32(p + at);
    const std::string type(reinterpret_cast<const char*>(p + at + 4), 4);
    for (char ch : type)
      if (!std::isalpha(static_cast<unsigned char>(ch))) {
        error = "a damaged PNG (a chunk without a name at byte " + std::to_string(at) + ")";
        return false;
      }
    if (len > 0x7fffffffu || at + 12 + len > n) {
      error = "a truncated PNG (it ends inside its " + type + " chunk)";
      return false;
    }
    const std::uint32_t crc =
        static_cast<std::uint32_t>(crc32(0, p + at + 4, static_cast<uInt>(len + 4)));
    if (crc != be32(p + at + 8 + len)) {
      error = "a damaged PNG (the " + type + " chunk's checksum is wrong)";
      return false;
    }
    if (first) {
      if (type != "IHDR" || len != 13) {
        error = "a damaged PNG (no IHDR chunk first)";
        return false;
      }
      width = be32(p + at + 8);
      height = be32(p + at + 12);
      first = false;
    }
    if (type == "IEND") return true;
    at += 12 + len;
  }
}

// A JPEG's size from its first frame header (SOFn), without decoding.
bool jpeg_size(const std::string& bytes, std::uint64_t& width, std::uint64_t& height,
               std::string& error) {
  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data());
  const std::size_t n = bytes.size();
  std::size_t at = 2;
  while (at + 4 <= n) {
    if (p[at] != 0xFF) break;
    const unsigned char marker = p[at + 1];
    if (marker == 0xFF) {
      ++at;
      continue;
    }
    const std::size_t len = (std::size_t{p[at + 2]} << 8) | p[at + 3];
    if ((marker >= 0xC0 && marker <= 0xCF) && marker != 0xC4 && marker != 0xC8 && marker != 0xCC) {
      if (at + 9 > n) break;
      height = (std::uint64_t{p[at + 5]} << 8) | p[at + 6];
      width = (std::uint64_t{p[at + 7]} << 8) | p[at + 8];
      if (n < 2 || p[n - 2] != 0xFF || p[n - 1] != 0xD9) {
        error = "a truncated JPEG (no end-of-image marker)";
        return false;
      }
      return true;
    }
    if (len < 2) break;
    at += 2 + len;
  }
  error = "a truncated or damaged JPEG (no frame header)";
  return false;
}

// A BMP's size from its info header (Windows BITMAPINFOHEADER or OS/2
// core header), without decoding; a negative height is a top-down picture.
bool bmp_size(const std::string& bytes, std::uint64_t& width, std::uint64_t& height,
              std::string& error) {
  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data());
  const auto le32 = [p](std::size_t at) {
    return std::uint32_t{p[at]} | std::uint32_t{p[at + 1]} << 8 | std::uint32_t{p[at + 2]} << 16 |
           std::uint32_t{p[at + 3]} << 24;
  };
  if (bytes.size() < 26) {
    error = "a truncated BMP (no info header)";
    return false;
  }
  if (le32(14) == 12) {  // OS/2 core header: 16-bit sizes
    width = std::uint32_t{p[18]} | std::uint32_t{p[19]} << 8;
    height = std::uint32_t{p[20]} | std::uint32_t{p[21]} << 8;
    return true;
  }
  const auto w = static_cast<std::int32_t>(le32(18));
  const auto h = static_cast<std::int32_t>(le32(22));
  width = static_cast<std::uint64_t>(w < 0 ? -static_cast<std::int64_t>(w) : w);
  height = static_cast<std::uint64_t>(h < 0 ? -static_cast<std::int64_t>(h) : h);
  return true;
}

}  // namespace

bool picture_size(const std::string& bytes, std::uint64_t& width, std::uint64_t& height,
                  std::string& error) {
  width = height = 0;
  static const char kPng[] = "\x89PNG\r\n\x1a\n";
  if (bytes.size() >= 8 && bytes.compare(0, 8, kPng, 8) == 0)
    return check_png(bytes, width, height, error);
  if (bytes.size() >= 3 && static_cast<unsigned char>(bytes[0]) == 0xFF &&
      static_cast<unsigned char>(bytes[1]) == 0xD8)
    return jpeg_size(bytes, width, height, error);
  if (bytes.size() >= 2 && bytes.compare(0, 2, "BM") == 0) return bmp_size(bytes, width, height, error);
  return true;  // another format (TIFF, WebP, ...): OpenCV's own limit applies (decode_picture)
}

bool decode_picture(const std::string& bytes, cv::Mat& out, std::string& error) {
  out.release();
  // The pixel limit before any pixel is decoded: from the header of a PNG
  // or JPEG; OpenCV applies the same limit to other formats (read once, at
  // its first decode).
  const std::uint64_t limit = max_picture_pixels();
  static const bool opencv_limit_set = [limit] {
    setenv("OPENCV_IO_MAX_IMAGE_PIXELS", std::to_string(limit).c_str(), 0);
    return true;
  }();
  (void)opencv_limit_set;
  std::uint64_t width = 0, height = 0;
  if (!picture_size(bytes, width, height, error)) return false;
  if (width * height > limit || width > (1u << 20) || height > (1u << 20)) {
    error = "a picture of " + std::to_string(width) + " x " + std::to_string(height) +
            " pixels, more than " + limit_text(limit, "CIRCDIAG_MAX_PIXELS", "pixels");
    return false;
  }
  cv::Mat picture;
  {
    try {
      const cv::Mat buf(1, static_cast<int>(bytes.size()), CV_8U, const_cast<char*>(bytes.data()));
      if (!bytes.empty() && bytes.size() < static_cast<std::size_t>(INT_MAX))
        picture = cv::imdecode(buf, cv::IMREAD_UNCHANGED);
    } catch (const cv::Exception&) {
      picture.release();
    }
  }
  if (picture.empty()) {
    error = width == 0 ? "not a picture OpenCV can read (nor one within " +
                             limit_text(limit, "CIRCDIAG_MAX_PIXELS", "pixels") + ")"
                       : "not a picture OpenCV can read";
    return false;
  }
  if (picture.depth() != CV_8U) picture.convertTo(picture, CV_8U, picture.depth() == CV_16U ? 1.0 / 256 : 1.0);
  out = picture;
  return true;
}

bool load_picture(const std::string& path, cv::Mat& out, std::string& error) {
  std::string bytes;
  if (!read_file_text(path, bytes, error)) return false;
  bool decoded = false;
  {
    // The decoders' own messages (libpng's "Not enough image data", libjpeg's
    // "Premature end of JPEG file", OpenCV's) go nowhere: circdiag says in
    // its one line what is wrong. Standard error is set aside for the call.
    struct QuietStderr {
      int saved = -1, null = -1;
      QuietStderr() {
        std::fflush(stderr);
        saved = dup(2);
        null = open("/dev/null", O_WRONLY | O_CLOEXEC);
        if (saved >= 0 && null >= 0) dup2(null, 2);
      }
      ~QuietStderr() {  // also when the decoder throws
        std::fflush(stderr);
        if (saved >= 0 && null >= 0) dup2(saved, 2);
        if (saved >= 0) close(saved);
        if (null >= 0) close(null);
      }
    } quiet;
    decoded = decode_picture(bytes, out, error);
  }
  if (!decoded) {
    error = "'" + path + "' is " + error;
    return false;
  }
  return true;
}

bool read_trace(const cv::Mat& input, TraceColour colour, ImageTrace& out, std::string& error) {
  out = ImageTrace{};
  if (input.empty() || input.rows < 32 || input.cols < 32) {
    error = "the picture is empty or too small (need at least 32x32 pixels)";
    return false;
  }
  cv::Mat bgr;
  if (input.channels() == 3) bgr = input;
  else if (input.channels() == 4) cv::cvtColor(input, bgr, cv::COLOR_BGRA2BGR);
  else if (input.channels() == 1) cv::cvtColor(input, bgr, cv::COLOR_GRAY2BGR);
  else {
    error = "unsupported picture format";
    return false;
  }
  if (bgr.depth() != CV_8U) bgr.convertTo(bgr, CV_8U);

  // 1. Denoise: a small Gaussian blur (JPEG speckle, single noisy pixels).
  cv::Mat smooth;
  cv::GaussianBlur(bgr, smooth, cv::Size(3, 3), 0.8);
  std::vector<cv::Mat> ch;
  cv::split(smooth, ch);  // b, g, r
  cv::Mat b, g, r;
  ch[0].convertTo(b, CV_16S);
  ch[1].convertTo(g, CV_16S);
  ch[2].convertTo(r, CV_16S);

  // 2. Keep one trace (by colour) and 3. binarise.
  auto select = [&](TraceColour c) {
    cv::Mat m;
    if (c == TraceColour::red) m = (r - g > 80) & (r > 100);
    else if (c == TraceColour::blue) m = (b - g > 80) & (b > 100);
    else {
      cv::Mat gray;
      cv::cvtColor(smooth, gray, cv::COLOR_BGR2GRAY);
      cv::threshold(gray, m, 0, 255, cv::THRESH_BINARY_INV | cv::THRESH_OTSU);
    }
    return m;
  };
  TraceColour used = colour;
  cv::Mat mask;
  if (colour == TraceColour::automatic) {
    used = TraceColour::dark;
    for (TraceColour c : {TraceColour::red, TraceColour::blue}) {
      cv::Mat m = select(c);
      if (cv::countNonZero(m) >= kMinTracePixels) {
        used = c;
        mask = m;
        break;
      }
    }
    if (mask.empty()) mask = select(TraceColour::dark);
  } else {
    mask = select(colour);
  }
  cv::morphologyEx(mask, mask, cv::MORPH_CLOSE, cv::getStructuringElement(cv::MORPH_RECT, {3, 3}));

  // The trace is the big connected part; text, grid ticks and specks go.
  cv::Mat labels, stats, centroids;
  int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
  int largest = 0;
  for (int i = 1; i < n; ++i) largest = std::max(largest, stats.at<int>(i, cv::CC_STAT_AREA));
  if (largest < kMinTracePixels) {
    error = std::string("no ") + trace_colour_name(used) + " trace found in the picture";
    return false;
  }
  cv::Mat keep = cv::Mat::zeros(mask.size(), CV_8U);
  for (int i = 1; i < n; ++i)
    if (stats.at<int>(i, cv::CC_STAT_AREA) >= largest / 10) keep.setTo(255, labels == i);

  // 4. Skeletonise. Zhang-Suen thinning peels one pixel per pass from each
  // side: its cost is (pixels of the trace's box) x (half the trace's
  // thickness), which for a filled area grows with the cube of its size.
  // Bounded before it starts: the thickness from the distance transform.
  const cv::Rect box = cv::boundingRect(keep);
  cv::Mat dist;
  cv::distanceTransform(keep(box), dist, cv::DIST_L2, 3);
  double half_thickness = 0;
  cv::minMaxLoc(dist, nullptr, &half_thickness);
  if (half_thickness > kMaxTraceHalfThicknessPx) {
    error = "the trace in the picture is " + std::to_string(static_cast<int>(2 * half_thickness)) +
            " px thick (a filled area, not a drawn line; at most " +
            std::to_string(static_cast<int>(2 * kMaxTraceHalfThicknessPx)) +
            " px): crop the picture to the trace";
    return false;
  }
  cv::Mat skel = cv::Mat::zeros(keep.size(), CV_8U);
  {
    // Thinned inside the trace's box (plus a border), not the whole picture.
    const cv::Rect pad =
        (box + cv::Size(2, 2) - cv::Point(1, 1)) & cv::Rect(0, 0, keep.cols, keep.rows);
    cv::Mat part;
    cv::ximgproc::thinning(keep(pad), part, cv::ximgproc::THINNING_ZHANGSUEN);
    part.copyTo(skel(pad));
  }
  std::vector<cv::Point> px;
  cv::findNonZero(skel, px);
  if (static_cast<int>(px.size()) < kMinTracePixels) {
    error = "the trace in the picture is too short to be a circle";
    return false;
  }
  out.skeleton.reserve(px.size());
  for (const cv::Point& p : px) out.skeleton.push_back({static_cast<double>(p.x), static_cast<double>(p.y)});
  // 5. Centre C.
  if (!fit_circle(out.skeleton, out.centre, out.mean_radius_px) || out.mean_radius_px < 20) {
    error = "the trace in the picture is not a circle";
    return false;
  }
  // It must go round the centre: every sector holds trace pixels.
  std::array<int, kSectorCount> per_sector{};
  for (const Point2& p : out.skeleton) ++per_sector[sector_of_offset(p.x - out.centre.x, p.y - out.centre.y)];
  for (int s = 0; s < kSectorCount; ++s)
    if (per_sector[s] == 0) {
      error = "the trace in the picture is not a full circle (sector " + std::to_string(s + 1) + " is empty)";
      return false;
    }
  out.colour = used;
  out.mask = keep;
  out.skeleton_image = skel;
  return true;
}

bool features_from_image(const ImageTrace& trace, double um_per_px, const FeatureSettings& settings,
                         FeatureVector& out, FeatureDetail* detail, std::string& error) {
  if (!(um_per_px > 0) || !std::isfinite(um_per_px)) {
    error = "the deviation scale (um per pixel) must be positive";
    return false;
  }
  const DisplayGeometry& g = display_geometry();
  const std::size_t n = trace.skeleton.size();
  // The deviation is taken from the mean radius over angle (as the sample
  // path's trace is), not over pixels: an outer part of the trace is longer
  // and holds more pixels.
  constexpr int kAngleBins = 720;
  std::vector<double> d(n), dev_um(n), bin_sum(kAngleBins, 0.0);
  std::vector<int> bin_count(kAngleBins, 0);
  for (std::size_t i = 0; i < n; ++i) {
    double dx = trace.skeleton[i].x - trace.centre.x, dy = trace.skeleton[i].y - trace.centre.y;
    d[i] = std::hypot(dx, dy);
    double phi = std::atan2(dy, dx) + M_PI;
    int b = std::clamp(static_cast<int>(phi / (2 * M_PI) * kAngleBins), 0, kAngleBins - 1);
    bin_sum[b] += d[i];
    ++bin_count[b];
  }
  double mean = 0;
  int filled = 0;
  for (int b = 0; b < kAngleBins; ++b)
    if (bin_count[b] > 0) {
      mean += bin_sum[b] / bin_count[b];
      ++filled;
    }
  mean /= std::max(filled, 1);
  double max_abs = 0;
  for (std::size_t i = 0; i < n; ++i) {
    dev_um[i] = (d[i] - mean) * um_per_px;
    max_abs = std::max(max_abs, std::fabs(dev_um[i]));
  }
  const double k = canonical_px_per_um(max_abs);
  std::vector<Point2> canon(n);
  for (std::size_t i = 0; i < n; ++i) {
    double ux = (trace.skeleton[i].x - trace.centre.x) / std::max(d[i], 1e-9);
    double uy = (trace.skeleton[i].y - trace.centre.y) / std::max(d[i], 1e-9);
    double rc = g.nominal_radius_px + k * dev_um[i];
    canon[i] = {g.center_px + rc * ux, g.center_px + rc * uy};
  }
  return features_from_points(canon, settings, out, detail, error);
}

FeatureAgreement compare_features(const FeatureVector& a, const FeatureVector& b) {
  FeatureAgreement r;
  for (int s = 0; s < kSectorCount; ++s) {
    r.max_radius_diff = std::max(r.max_radius_diff, std::fabs(a[s] - b[s]));
    r.max_count_diff = std::max(r.max_count_diff, std::fabs(a[kSectorCount + s] - b[kSectorCount + s]));
  }
  return r;
}

}  // namespace circdiag::recognition

#include "png.h"

#include <zlib.h>

#include <algorithm>
#include <cstdint>
#include <thread>

namespace circdiag {
namespace {

void put_u32(std::vector<unsigned char>& out, std::uint32_t v) {
  for (int shift = 24; shift >= 0; shift -= 8) out.push_back(static_cast<unsigned char>(v >> shift));
}

void put_chunk(std::vector<unsigned char>& out, const char* type, const unsigned char* data, std::size_t size) {
  put_u32(out, static_cast<std::uint32_t>(size));
  const std::size_t start = out.size();
  out.insert(out.end(), type, type + 4);
  if (size) out.insert(out.end(), data, data + size);
  put_u32(out, static_cast<std::uint32_t>(crc32(0, out.data() + start, static_cast<uInt>(size + 4))));
}

// One band of rows: filtered (a filter byte, then RGB bytes minus the
// pixel to the left) and deflated as raw deflate blocks.
struct Band {
  int first_row = 0, end_row = 0;
  std::vector<unsigned char> filtered, deflated;
  std::uint32_t adler = 1;
  bool ok = false;
};

void encode_band(const cv::Mat& bgr, bool last, Band& band) {
  const std::size_t row_bytes = static_cast<std::size_t>(bgr.cols) * 3, stride = row_bytes + 1;
  band.filtered.resize(stride * static_cast<std::size_t>(band.end_row - band.first_row));
  std::vector<unsigned char> rgb(row_bytes);
  for (int y = band.first_row; y < band.end_row; ++y) {
    const unsigned char* src = bgr.ptr<unsigned char>(y);
    for (std::size_t x = 0; x < row_bytes; x += 3) {
      rgb[x] = src[x + 2];
      rgb[x + 1] = src[x + 1];
      rgb[x + 2] = src[x];
    }
    unsigned char* dst = &band.filtered[static_cast<std::size_t>(y - band.first_row) * stride];
    dst[0] = 1;  // Sub
    for (std::size_t i = 0; i < 3 && i < row_bytes; ++i) dst[1 + i] = rgb[i];
    for (std::size_t i = 3; i < row_bytes; ++i) dst[1 + i] = static_cast<unsigned char>(rgb[i] - rgb[i - 3]);
  }
  band.adler = static_cast<std::uint32_t>(adler32(1, band.filtered.data(), static_cast<uInt>(band.filtered.size())));
  z_stream z{};
  if (deflateInit2(&z, 1, Z_DEFLATED, -15, 8, Z_DEFAULT_STRATEGY) != Z_OK) return;
  band.deflated.resize(deflateBound(&z, static_cast<uLong>(band.filtered.size())) + 16);
  z.next_in = band.filtered.data();
  z.avail_in = static_cast<uInt>(band.filtered.size());
  z.next_out = band.deflated.data();
  z.avail_out = static_cast<uInt>(band.deflated.size());
  const int rc = deflate(&z, last ? Z_FINISH : Z_SYNC_FLUSH);
  band.ok = last ? rc == Z_STREAM_END : (rc == Z_OK && z.avail_in == 0);
  band.deflated.resize(band.deflated.size() - z.avail_out);
  deflateEnd(&z);
}

}  // namespace

bool encode_png(const cv::Mat& bgr, int threads, std::vector<unsigned char>& png, std::string& error) {
  if (bgr.empty() || bgr.type() != CV_8UC3) {
    error = "cannot encode the plot: not an 8-bit colour image";
    return false;
  }
  const int bands = std::clamp(threads, 1, std::max(1, bgr.rows / 16));
  std::vector<Band> band(static_cast<std::size_t>(bands));
  for (int b = 0; b < bands; ++b) {
    band[static_cast<std::size_t>(b)].first_row = static_cast<int>(static_cast<long>(bgr.rows) * b / bands);
    band[static_cast<std::size_t>(b)].end_row = static_cast<int>(static_cast<long>(bgr.rows) * (b + 1) / bands);
  }
  std::vector<std::thread> helpers;
  for (int b = 1; b < bands; ++b)
    helpers.emplace_back([&, b] { encode_band(bgr, b == bands - 1, band[static_cast<std::size_t>(b)]); });
  encode_band(bgr, bands == 1, band[0]);
  for (auto& h : helpers) h.join();
  std::vector<unsigned char> zlib_stream = {0x78, 0x01};  // deflate, 32 KiB window, fastest level
  std::uint32_t adler = band[0].adler;
  for (std::size_t b = 0; b < band.size(); ++b) {
    if (!band[b].ok) {
      error = "cannot encode the plot: zlib failed";
      return false;
    }
    zlib_stream.insert(zlib_stream.end(), band[b].deflated.begin(), band[b].deflated.end());
    if (b > 0) adler = static_cast<std::uint32_t>(adler32_combine(adler, band[b].adler, static_cast<z_off_t>(band[b].filtered.size())));
  }
  put_u32(zlib_stream, adler);
  png.assign({0x89, 'P', 'N', 'G', 0x0d, 0x0a, 0x1a, 0x0a});
  unsigned char header[13];
  const std::uint32_t width = static_cast<std::uint32_t>(bgr.cols), height = static_cast<std::uint32_t>(bgr.rows);
  for (int i = 0; i < 4; ++i) {
    header[i] = static_cast<unsigned char>(width >> (24 - 8 * i));
    header[4 + i] = static_cast<unsigned char>(height >> (24 - 8 * i));
  }
  header[8] = 8;   // bits per channel
  header[9] = 2;   // RGB
  header[10] = 0;  // deflate
  header[11] = 0;  // adaptive filtering (each row names its filter)
  header[12] = 0;  // not interlaced
  put_chunk(png, "IHDR", header, sizeof header);
  put_chunk(png, "IDAT", zlib_stream.data(), zlib_stream.size());
  put_chunk(png, "IEND", nullptr, 0);
  return true;
}

}  // namespace circdiag

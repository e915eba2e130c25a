// PNG encoding of the plots on several threads: the rows are split into
// bands, each band is filtered (PNG's "Sub" filter) and deflated on its own
// thread, and the raw deflate streams are joined into one zlib stream
// (pigz's method: every band but the last ends on a byte boundary with a
// sync flush; the Adler-32 checksums are combined). The file is an ordinary
// 8-bit RGB PNG that any reader opens. OpenCV's imencode does the same
// work on one thread (9.7 ms for the 1680 x 600 plot here, 5.8 ms on two).
#pragma once
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace circdiag {

// Encodes an 8-bit 3-channel BGR image (OpenCV's order) as PNG, deflated
// on up to `threads` threads (zlib level 1). Returns false with a one-line
// message on an empty or wrong-type image or a zlib failure.
bool encode_png(const cv::Mat& bgr, int threads, std::vector<unsigned char>& png, std::string& error);

}  // namespace circdiag

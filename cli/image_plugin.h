// `circdiag image` lives in a plug-in, libcircdiag_image_verb.so (cli/image_cli.cc):
// it alone links OpenCV's imgcodecs and ximgproc, which need ~125 shared
// libraries (GDAL, DICOM readers, codecs) that every other verb, the
// operator panel's `circdiag analyze` above all, would otherwise load at
// start (issue 14 §4). cmd_image() (cli/image_plugin.cc) opens it beside the
// executable (the build tree) or in ../lib/circdiag (the install).
#pragma once
#include <string>
#include <vector>

#define CIRCDIAG_IMAGE_PLUGIN "libcircdiag_image_verb.so"
#define CIRCDIAG_IMAGE_SYMBOL "circdiag_image_verb"

extern "C" __attribute__((visibility("default"))) int circdiag_image_verb(
    const std::vector<std::string>* args);

namespace circdiag::cli {
int cmd_image_in_plugin(const std::vector<std::string>& args);
}

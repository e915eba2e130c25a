// The plots of one analysed test, drawn with OpenCV: the polar error plot as
// machine builders know it (nominal circle, magnified deviation, CCW and CW
// traces, µm scale) with the model overlaid; the residual in the same polar
// view; and the residual by sector for both directions.
#pragma once
#include <string>
#include <vector>

#include "analysis.h"

namespace circdiag {

// Writes a PNG atomically. Returns false with a one-line message.
bool write_plots(const AnalysisResult& result, const std::string& png_path, std::string& error);

// A series (algo/series.h): each test's polar plot of measured and model
// side by side, titled with its label, under one title. PNG, atomic.
bool write_series_plot(const std::vector<const AnalysisResult*>& tests,
                       const std::vector<std::string>& labels, const std::string& title,
                       const std::string& path, std::string& error);

// Two tests of the same circle (before and after compensation) in one polar
// plot at the same magnification, each CCW and CW, with their G. PNG, atomic.
bool write_polar_overlay(const CircleTest& first, const CircleTest& second, const std::string& first_label,
                         const std::string& second_label, const std::string& png_path, std::string& error);

}  // namespace circdiag

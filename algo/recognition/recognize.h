// The paper's graphic recognition applied to one analysed test: features of
// both runs, the SVM class and the RBF network outputs. Implemented in
// algo/recognition/.
#pragma once
#include <string>

#include "../circle_test.h"
#include "../trajectory.h"
#include "result.h"

namespace circdiag {

// Fills `out` from the trajectory and its runs, with the models in
// `model_dir` ("" = the default place). The features are taken in the
// test's (first, second) coordinates, the sectors starting at the first
// axis, so the XY models answer for any plane by axis role: the classes
// are named for the test's plane (class_names_in_plane). Returns false with a one-line
// message when the models are missing, corrupt or trained on other features.
bool recognize(const Trajectory& traj, const CircleTest& test, const std::string& model_dir,
               RecognitionResult& out, std::string& error);

// The default model folder: $CIRCDIAG_MODELS, else the installed share
// folder, else the build tree's models/.
std::string default_model_dir();

}  // namespace circdiag

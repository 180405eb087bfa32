// A small computation through Eigen and OpenCV, so the Python side can prove the native module
// really runs inside Blender (not just imports).
#pragma once
#include <string>

namespace reenact {
// Solves a fixed 3x3 system with Eigen and blurs a synthetic image with OpenCV; returns
// ||x - x_true|| + |sum(blurred) - sum(image)| / sum(image), which is ~0 when both work.
double selftest_residual();
std::string build_info();
}  // namespace reenact

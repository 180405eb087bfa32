#include "reenact/selftest.hpp"

#include <Eigen/Dense>
#include <opencv2/core.hpp>
#include <opencv2/core/version.hpp>
#include <opencv2/imgproc.hpp>

namespace reenact {

double selftest_residual() {
  Eigen::Matrix3d A;
  A << 4, 1, 0, 1, 3, 1, 0, 1, 2;
  const Eigen::Vector3d x_true(1.0, -2.0, 0.5);
  const Eigen::Vector3d x = A.ldlt().solve(A * x_true);
  cv::Mat image(32, 32, CV_64F, cv::Scalar(0.0));
  cv::circle(image, {16, 16}, 6, cv::Scalar(1.0), -1);
  cv::Mat blurred;
  // A normalised box filter with reflected borders keeps the image sum unchanged up to border
  // effects, which are zero here because the disc is far from the border.
  cv::blur(image, blurred, {5, 5}, {-1, -1}, cv::BORDER_REFLECT);
  const double s0 = cv::sum(image)[0], s1 = cv::sum(blurred)[0];
  return (x - x_true).norm() + std::abs(s1 - s0) / s0;
}

std::string build_info() {
  return std::string("reenact native: Eigen ") + std::to_string(EIGEN_WORLD_VERSION) + "." +
         std::to_string(EIGEN_MAJOR_VERSION) + "." + std::to_string(EIGEN_MINOR_VERSION) +
         ", OpenCV " + CV_VERSION;
}

}  // namespace reenact

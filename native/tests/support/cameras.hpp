// Test cameras shared by the native tests.
#pragma once

#include "reenact/camera.hpp"

namespace reenact_test {

using namespace reenact;

// OpenCV camera at `eye` looking at `target`, world Z up.
inline Camera look_at(const Vec3& eye, const Vec3& target, double f = 800, int w = 640, int h = 480) {
  Camera c;
  c.f = f;
  c.cx = 0.5 * w - 0.5;
  c.cy = 0.5 * h - 0.5;
  c.width = w;
  c.height = h;
  const Vec3 z = (target - eye).normalized();
  const Vec3 x = z.cross(Vec3::UnitZ()).normalized();
  const Vec3 y = z.cross(x);
  Eigen::Matrix3d R;
  R.row(0) = x;
  R.row(1) = y;
  R.row(2) = z;
  c.cam_from_world.linear() = R;
  c.cam_from_world.translation() = -R * eye;
  return c;
}

}  // namespace reenact_test

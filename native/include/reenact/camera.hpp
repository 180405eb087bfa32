// Pinhole camera of seed eq. 1-2, in OpenCV's convention: camera x right, y down, z forward;
// pixel (X, Y) = (f x / z + cx, f y / z + cy). cam_from_world may change per frame (a solved
// moving camera). The add-on converts Blender's camera (looking along -Z, Y up) to this.
#pragma once

#include "reenact/body.hpp"

namespace reenact {

struct Camera {
  double f = 1000.0;          // focal length in pixels
  double cx = 320.0, cy = 240.0;
  int width = 640, height = 480;
  Isometry3 cam_from_world = Isometry3::Identity();

  Eigen::Vector2d project(const Vec3& p_world) const;
  Vec3 to_camera(const Vec3& p_world) const { return cam_from_world * p_world; }
};

// Row G^T J of seed eq. 5/8 (1 x nv) for a model point with Jacobian J_p_q (world frame) and
// image gradients (E_X, E_Y) at its projection.
Eigen::RowVectorXd gradient_row(const Camera& camera, const Vec3& p_world,
                                const Eigen::Ref<const MatX>& J_p_q, double E_X, double E_Y);

}  // namespace reenact

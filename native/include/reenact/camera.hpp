// Pinhole camera of seed eq. 1-2, in OpenCV's convention: camera x right, y down, z forward;
// pixel (X, Y) = (f x / z + cx, f y / z + cy). cam_from_world may change per frame (a solved
// moving camera). The add-on converts Blender's camera (looking along -Z, Y up) to this.
#pragma once

#include "reenact/kinematics.hpp"

namespace reenact {

struct Camera {
  double f = 1000.0;          // focal length in pixels
  double cx = 320.0, cy = 240.0;
  int width = 640, height = 480;
  Isometry3 cam_from_world = Isometry3::Identity();

  Eigen::Vector2d project(const Vec3& p_world) const;
  Vec3 to_camera(const Vec3& p_world) const { return cam_from_world * p_world; }
  Vec3 center_world() const { return cam_from_world.inverse().translation(); }
  // Throws std::invalid_argument naming the bad field (f, size, non-rigid cam_from_world).
  void validate() const;
};

// The camera of a pyramid level: f, cx, cy and the image size scaled (frames.hpp: a level's
// pixels per level-0 pixel).
Camera level_camera(const Camera& camera, double scale);

// Row G^T J of seed eq. 5/8 (1 x nv) for a model point with Jacobian J_p_q (world frame) and
// image gradients (E_X, E_Y) at its projection. Eq. 5 lives in camera coordinates with (X, Y)
// measured from the principal point, so G is taken to the world by R_cam_from_world^T.
Eigen::RowVectorXd gradient_row(const Camera& camera, const Vec3& p_world,
                                const Eigen::Ref<const MatX>& J_p_q, double E_X, double E_Y);

// G in world coordinates (3-vector) for one point: gradient_row == G_world^T J_p_q.
Vec3 gradient_world(const Camera& camera, const Vec3& p_world, double E_X, double E_Y);

// Rows G^T J for many points at once (row i for point i on segments[i]), written into
// rows (N x nv), without forming any 3 x nv Jacobian: entry for world axis a at joint origin o
// is G.(a x (p - o)) = a.((p - o) x G). Needs forward_kinematics on data.
void gradient_rows(const Camera& camera, const Model& model, const Data& data,
                   const Eigen::Ref<const Eigen::VectorXi>& segments, const Eigen::Ref<const Points3>& p_world,
                   const Eigen::Ref<const VecX>& E_X, const Eigen::Ref<const VecX>& E_Y,
                   Eigen::Ref<MatX> rows);

// The 2 x nv Jacobian of the pixel position of a point (seed eq. 2 with eq. 7), for keypoint /
// marker terms. J_p_q in world coordinates.
Eigen::Matrix<double, 2, Eigen::Dynamic> pixel_jacobian(const Camera& camera, const Vec3& p_world,
                                                        const Eigen::Ref<const MatX>& J_p_q);

// Project many points: pixels (N x 2) and camera depth z (N). Points with z <= 0 get NaN pixels.
// How many of the model's landmarks (joints, head top, hand tips, toes) at `pose` lie in front of
// the camera and (unless `in_front_only`) inside its image: 0 means the body is outside the camera
// view, which the tracker and the 2D alignment report instead of "tracking" an empty image.
int landmarks_in_view(const Model& model, const Pose& pose, const Camera& camera, bool in_front_only = false);

void project_points(const Camera& camera, const Eigen::Ref<const Points3>& p_world,
                    Eigen::Ref<Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>> pixels,
                    Eigen::Ref<VecX> depth);

}  // namespace reenact

// Pinhole camera (seed eq. 1-2) and the spatio-temporal gradient rows of eq. 5/8.
#include "reenact/camera.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace reenact {

void Camera::validate() const {
  if (!(f > 0.0) || !std::isfinite(f)) throw std::invalid_argument("camera: focal length f must be > 0 (pixels)");
  if (width <= 0 || height <= 0) throw std::invalid_argument("camera: width and height must be positive");
  if (!std::isfinite(cx) || !std::isfinite(cy)) throw std::invalid_argument("camera: principal point is not finite");
  const Eigen::Matrix3d R = cam_from_world.linear();
  if (!R.allFinite() || !cam_from_world.translation().allFinite() ||
      (R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-6 || R.determinant() < 0.0)
    throw std::invalid_argument("camera: cam_from_world must be a rigid transform (rotation + translation)");
}

Camera level_camera(const Camera& camera, double scale) {
  Camera c = camera;
  c.f *= scale;
  c.cx *= scale;
  c.cy *= scale;
  c.width = std::max(1, int(std::lround(camera.width * scale)));
  c.height = std::max(1, int(std::lround(camera.height * scale)));
  return c;
}

Eigen::Vector2d Camera::project(const Vec3& p_world) const {
  const Vec3 p = cam_from_world * p_world;
  return {f * p.x() / p.z() + cx, f * p.y() / p.z() + cy};
}

Vec3 gradient_world(const Camera& camera, const Vec3& p_world, double E_X, double E_Y) {
  const Vec3 p = camera.cam_from_world * p_world;
  const double inv_z = 1.0 / p.z();
  const double X = camera.f * p.x() * inv_z, Y = camera.f * p.y() * inv_z;  // from the principal point
  const Vec3 G(camera.f * E_X * inv_z, camera.f * E_Y * inv_z, -(X * E_X + Y * E_Y) * inv_z);
  return camera.cam_from_world.linear().transpose() * G;
}

Eigen::RowVectorXd gradient_row(const Camera& camera, const Vec3& p_world, const Eigen::Ref<const MatX>& J_p_q,
                                double E_X, double E_Y) {
  if (J_p_q.rows() != 3) throw std::invalid_argument("gradient_row: J_p_q must have 3 rows");
  return gradient_world(camera, p_world, E_X, E_Y).transpose() * J_p_q;
}

void gradient_rows(const Camera& camera, const Model& model, const Data& data,
                   const Eigen::Ref<const Eigen::VectorXi>& segments, const Eigen::Ref<const Points3>& p_world,
                   const Eigen::Ref<const VecX>& E_X, const Eigen::Ref<const VecX>& E_Y, Eigen::Ref<MatX> rows) {
  const Eigen::Index n = p_world.rows();
  if (segments.size() != n || E_X.size() != n || E_Y.size() != n)
    throw std::invalid_argument("gradient_rows: segments, E_X and E_Y must have one entry per point (" +
                                std::to_string(n) + ")");
  if (rows.rows() != n || rows.cols() != model.nv)
    throw std::invalid_argument("gradient_rows: rows must be " + std::to_string(n) + " x " + std::to_string(model.nv));
  rows.setZero();
  const int nseg = static_cast<int>(model.size());
  for (Eigen::Index i = 0; i < n; ++i) {
    const int k = segments[i];
    if (k < 0 || k >= nseg) throw std::invalid_argument("gradient_rows: segment index out of range");
    const Vec3 p = p_world.row(i).transpose();
    const Vec3 g = gradient_world(camera, p, E_X[i], E_Y[i]);
    for (int j : model.support[k]) {
      const Segment& s = model.segments[j];
      const Isometry3& w = data.world_from_segment[j];
      const Vec3 u = (p - w.translation()).cross(g);  // a.(r x g) == g.(a x r)
      const Eigen::Matrix3d& R = w.linear();
      switch (s.joint) {
        case JointType::Root:
          rows.row(i).segment<3>(s.idx_v) = g.transpose();
          rows.row(i).segment<3>(s.idx_v + 3) = (R.transpose() * u).transpose();
          break;
        case JointType::Ball: rows.row(i).segment<3>(s.idx_v) = (R.transpose() * u).transpose(); break;
        case JointType::Hinge: rows(i, s.idx_v) = (R * s.hinge_axis).dot(u); break;
      }
    }
  }
}

Eigen::Matrix<double, 2, Eigen::Dynamic> pixel_jacobian(const Camera& camera, const Vec3& p_world,
                                                        const Eigen::Ref<const MatX>& J_p_q) {
  if (J_p_q.rows() != 3) throw std::invalid_argument("pixel_jacobian: J_p_q must have 3 rows");
  const Vec3 p = camera.cam_from_world * p_world;
  const double inv_z = 1.0 / p.z();
  const double X = camera.f * p.x() * inv_z, Y = camera.f * p.y() * inv_z;
  Eigen::Matrix<double, 2, 3> P;
  P << camera.f * inv_z, 0.0, -X * inv_z, 0.0, camera.f * inv_z, -Y * inv_z;
  return (P * camera.cam_from_world.linear()) * J_p_q;
}

void project_points(const Camera& camera, const Eigen::Ref<const Points3>& p_world,
                    Eigen::Ref<Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>> pixels,
                    Eigen::Ref<VecX> depth) {
  const Eigen::Index n = p_world.rows();
  if (pixels.rows() != n || depth.size() != n)
    throw std::invalid_argument("project_points: output sizes must match the number of points");
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (Eigen::Index i = 0; i < n; ++i) {
    const Vec3 p = camera.cam_from_world * Vec3(p_world.row(i).transpose());
    depth[i] = p.z();
    if (p.z() > 0.0) {
      pixels(i, 0) = camera.f * p.x() / p.z() + camera.cx;
      pixels(i, 1) = camera.f * p.y() / p.z() + camera.cy;
    } else {
      pixels(i, 0) = pixels(i, 1) = nan;
    }
  }
}

int landmarks_in_view(const Model& model, const Pose& pose, const Camera& camera, bool in_front_only) {
  Data data(model);
  forward_kinematics(model, data, pose);
  const Points3 L = landmark_positions(model, data);
  int n = 0;
  for (Eigen::Index i = 0; i < L.rows(); ++i) {
    const Vec3 pc = camera.cam_from_world * Vec3(L.row(i).transpose());
    if (!(pc.z() > 1e-3)) continue;
    if (in_front_only) {
      ++n;
      continue;
    }
    const double X = camera.f * pc.x() / pc.z() + camera.cx, Y = camera.f * pc.y() / pc.z() + camera.cy;
    if (X >= 0 && X <= camera.width - 1 && Y >= 0 && Y <= camera.height - 1) ++n;
  }
  return n;
}

}  // namespace reenact

// Kinematics: forward kinematics, Jacobians, SO(3) exp / log, pose manifold.
#include "reenact/kinematics.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace reenact {

// ---------------------------------------------------------------------------------------------
// SO(3) exp / log on unit quaternions.

Quat quat_exp(const Vec3& omega) {
  const double theta = omega.norm();
  if (theta < 1e-8) {
    // Second-order series keeps integrate/difference consistent for tiny increments.
    Quat q(1.0 - theta * theta / 8.0, 0.5 * omega.x(), 0.5 * omega.y(), 0.5 * omega.z());
    return q.normalized();
  }
  const double s = std::sin(0.5 * theta) / theta;
  return Quat(std::cos(0.5 * theta), s * omega.x(), s * omega.y(), s * omega.z());
}

Vec3 quat_log(const Quat& q_in) {
  Quat q = q_in;
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();  // shortest rotation: angle in [0, pi]
  const Vec3 v = q.vec();
  const double sn = v.norm();
  if (sn < 1e-8) return v * (2.0 / q.w());  // theta ~ 2 sn / w
  const double theta = 2.0 * std::atan2(sn, q.w());
  return v * (theta / sn);
}

Data::Data(const Model& model)
    : world_from_segment(model.size(), Isometry3::Identity()), J(MatX::Zero(3, model.nv)) {}

// ---------------------------------------------------------------------------------------------
// Kinematics

static void check_pose(const Model& model, const Pose& pose, const char* what) {
  if (pose.rotations.size() != model.size())
    throw std::invalid_argument(std::string(what) + ": pose has " + std::to_string(pose.rotations.size()) +
                                " rotations, model has " + std::to_string(model.size()) + " segments");
}

void forward_kinematics(const Model& model, Data& data, const Pose& pose) {
  check_pose(model, pose, "forward_kinematics");
  if (data.world_from_segment.size() != model.size()) data.world_from_segment.resize(model.size());
  for (std::size_t k = 0; k < model.size(); ++k) {
    const Segment& s = model.segments[k];
    const Eigen::Matrix3d R = pose.rotations[k].normalized().toRotationMatrix();
    Isometry3& out = data.world_from_segment[k];
    if (s.parent < 0) {
      out.linear() = s.parent_from_segment_rest.linear() * R;
      out.translation() = pose.root_translation;
    } else {
      const Isometry3& wp = data.world_from_segment[s.parent];
      out.linear() = wp.linear() * s.parent_from_segment_rest.linear() * R;
      out.translation() = wp * s.parent_from_segment_rest.translation();
    }
    out.makeAffine();
  }
}

// Columns of one joint for point p: root [I | a_i x (p - o)], ball a_i x (p - o), hinge one.
template <typename Block>
static inline void fill_joint_columns(const Segment& s, const Isometry3& w, const Vec3& p, Block&& J) {
  const Vec3 r = p - w.translation();
  const Eigen::Matrix3d& R = w.linear();
  switch (s.joint) {
    case JointType::Root:
      J.template middleCols<3>(s.idx_v).setIdentity();
      for (int i = 0; i < 3; ++i) J.col(s.idx_v + 3 + i) = R.col(i).cross(r);
      break;
    case JointType::Ball:
      for (int i = 0; i < 3; ++i) J.col(s.idx_v + i) = R.col(i).cross(r);
      break;
    case JointType::Hinge:
      J.col(s.idx_v) = (R * s.hinge_axis).cross(r);
      break;
  }
}

void point_jacobian(const Model& model, const Data& data, int segment, const Vec3& p_world,
                    Eigen::Ref<MatX> J_p_q) {
  if (segment < 0 || segment >= static_cast<int>(model.size()))
    throw std::invalid_argument("point_jacobian: segment " + std::to_string(segment) + " out of range");
  if (J_p_q.rows() != 3 || J_p_q.cols() != model.nv)
    throw std::invalid_argument("point_jacobian: J_p_q must be 3 x " + std::to_string(model.nv));
  J_p_q.setZero();
  for (int j : model.support[segment])
    fill_joint_columns(model.segments[j], data.world_from_segment[j], p_world, J_p_q);
}

void points_jacobian(const Model& model, const Data& data, const Eigen::Ref<const Eigen::VectorXi>& segments,
                     const Eigen::Ref<const Points3>& p_world, Eigen::Ref<MatX> J_p_q) {
  const Eigen::Index n = p_world.rows();
  if (segments.size() != n)
    throw std::invalid_argument("points_jacobian: segments has " + std::to_string(segments.size()) +
                                " entries, p_world has " + std::to_string(n) + " rows");
  if (J_p_q.rows() != 3 * n || J_p_q.cols() != model.nv)
    throw std::invalid_argument("points_jacobian: J_p_q must be " + std::to_string(3 * n) + " x " +
                                std::to_string(model.nv));
  J_p_q.setZero();
  const int nseg = static_cast<int>(model.size());
  for (Eigen::Index i = 0; i < n; ++i) {
    const int k = segments[i];
    if (k < 0 || k >= nseg) throw std::invalid_argument("points_jacobian: segment index out of range");
    const Vec3 p = p_world.row(i).transpose();
    auto block = J_p_q.middleRows<3>(3 * i);
    for (int j : model.support[k]) fill_joint_columns(model.segments[j], data.world_from_segment[j], p, block);
  }
}

Points3 landmark_positions(const Model& model, const Data& data) {
  Points3 out(model.landmarks.size(), 3);
  for (std::size_t i = 0; i < model.landmarks.size(); ++i) {
    const Landmark& l = model.landmarks[i];
    out.row(i) = (data.world_from_segment[l.segment] * l.p_segment).transpose();
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Pose manifold

Pose integrate(const Model& model, const Pose& pose, const Eigen::Ref<const VecX>& qdot, double dt) {
  check_pose(model, pose, "integrate");
  if (qdot.size() != model.nv)
    throw std::invalid_argument("integrate: qdot has size " + std::to_string(qdot.size()) + ", model nv is " +
                                std::to_string(model.nv));
  Pose out = pose;
  for (std::size_t k = 0; k < model.size(); ++k) {
    const Segment& s = model.segments[k];
    Vec3 omega;
    switch (s.joint) {
      case JointType::Root:
        out.root_translation += qdot.segment<3>(s.idx_v) * dt;
        omega = qdot.segment<3>(s.idx_v + 3) * dt;
        break;
      case JointType::Ball: omega = qdot.segment<3>(s.idx_v) * dt; break;
      case JointType::Hinge: omega = s.hinge_axis * (qdot[s.idx_v] * dt); break;
    }
    out.rotations[k] = (pose.rotations[k].normalized() * quat_exp(omega)).normalized();
  }
  return out;
}

VecX difference(const Model& model, const Pose& a, const Pose& b) {
  check_pose(model, a, "difference (a)");
  check_pose(model, b, "difference (b)");
  VecX qdot = VecX::Zero(model.nv);
  for (std::size_t k = 0; k < model.size(); ++k) {
    const Segment& s = model.segments[k];
    const Vec3 omega = quat_log(a.rotations[k].normalized().conjugate() * b.rotations[k].normalized());
    switch (s.joint) {
      case JointType::Root:
        qdot.segment<3>(s.idx_v) = b.root_translation - a.root_translation;
        qdot.segment<3>(s.idx_v + 3) = omega;
        break;
      case JointType::Ball: qdot.segment<3>(s.idx_v) = omega; break;
      case JointType::Hinge: qdot[s.idx_v] = omega.dot(s.hinge_axis); break;
    }
  }
  return qdot;
}

void clamp_to_limits(const Model& model, Pose& pose) {
  check_pose(model, pose, "clamp_to_limits");
  for (std::size_t k = 0; k < model.size(); ++k) {
    const Segment& s = model.segments[k];
    if (s.joint == JointType::Root) continue;
    const Vec3 w = quat_log(pose.rotations[k].normalized());
    if (s.joint == JointType::Hinge) {
      const double angle = std::clamp(w.dot(s.hinge_axis), s.lower_limit[0], s.upper_limit[0]);
      pose.rotations[k] = quat_exp(s.hinge_axis * angle);
    } else {
      const Vec3 c = w.cwiseMax(s.lower_limit).cwiseMin(s.upper_limit);
      if (c != w) pose.rotations[k] = quat_exp(c);
    }
  }
}

}  // namespace reenact

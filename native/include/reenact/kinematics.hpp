// Kinematics of the robot model (layer "kinematics", over body.hpp): forward kinematics into a
// Data, point Jacobians (seed eq. 7), the exp map on SO(3), and the pose manifold (integrate,
// difference, joint limits). Conventions of Pose and qdot: body.hpp.
#pragma once

#include "reenact/body.hpp"

namespace reenact {

struct Data {
  explicit Data(const Model& model);
  std::vector<Isometry3> world_from_segment;  // after forward_kinematics
  MatX J;                                     // scratch 3 x nv
};

// World positions of all landmarks at a pose (after forward_kinematics), one row each.
Points3 landmark_positions(const Model& model, const Data& data);

void forward_kinematics(const Model& model, Data& data, const Pose& pose);

// dp/dqdot for a world point p rigidly attached to `segment` (seed eq. 7), 3 x nv, written into
// `J_p_q`. Requires forward_kinematics on `data` first.
void point_jacobian(const Model& model, const Data& data, int segment, const Vec3& p_world,
                    Eigen::Ref<MatX> J_p_q);
// Many points at once: rows 3i..3i+2 of J_p_q (3N x nv) are point i's Jacobian.
void points_jacobian(const Model& model, const Data& data, const Eigen::Ref<const Eigen::VectorXi>& segments,
                     const Eigen::Ref<const Points3>& p_world, Eigen::Ref<MatX> J_p_q);

// Rotation vector <-> unit quaternion (exp map on SO(3)).
Quat quat_exp(const Vec3& omega);
Vec3 quat_log(const Quat& q);

Pose integrate(const Model& model, const Pose& pose, const Eigen::Ref<const VecX>& qdot,
               double dt = 1.0);
// qdot such that integrate(model, a, qdot, 1) == b (hinge: projected on the axis).
VecX difference(const Model& model, const Pose& a, const Pose& b);

// Clamp each joint's rotation vector into its limits (hinge: angle).
void clamp_to_limits(const Model& model, Pose& pose);

}  // namespace reenact

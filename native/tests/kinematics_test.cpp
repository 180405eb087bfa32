#include <gtest/gtest.h>

#include <random>

#include "reenact/body.hpp"
#include "reenact/kinematics.hpp"

using namespace reenact;

namespace {

Pose random_pose(const Model& model, std::mt19937& rng, double scale = 0.6) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Pose p = Pose::rest(model);
  p.root_translation += Vec3(u(rng), u(rng), u(rng)) * 0.3;
  for (std::size_t k = 0; k < model.size(); ++k) {
    const Segment& s = model.segments[k];
    if (s.joint == JointType::Hinge)
      p.rotations[k] = quat_exp(s.hinge_axis * (0.5 * (u(rng) + 1.0) * 2.0));
    else
      p.rotations[k] = quat_exp(Vec3(u(rng), u(rng), u(rng)) * scale);
  }
  return p;
}

Vec3 landmark(const Model& m, const Data& d, const std::string& name) {
  const int i = m.landmark_index(name);
  EXPECT_GE(i, 0) << name;
  return d.world_from_segment[m.landmarks[i].segment] * m.landmarks[i].p_segment;
}

}  // namespace

TEST(kinematics, standard_human_structure) {
  const Model m = standard_human(1.75);
  EXPECT_EQ(m.size(), 17u);
  EXPECT_EQ(m.segments[0].joint, JointType::Root);
  EXPECT_EQ(m.nv, 6 + 3 * 12 + 4);  // root, 12 balls, 2 elbows + 2 knees
  for (std::size_t k = 1; k < m.size(); ++k) EXPECT_LT(m.segments[k].parent, static_cast<int>(k));
  EXPECT_EQ(m.segments[m.segment_index("forearm.L")].joint, JointType::Hinge);
  EXPECT_EQ(m.segments[m.segment_index("shin.R")].joint, JointType::Hinge);
  EXPECT_EQ(m.segment_index("nonexistent"), -1);
  // The rest pose reproduces the joints it was built from, and every frame is a rotation.
  const HumanJoints j = standard_human_joints(1.75);
  Data d(m);
  forward_kinematics(m, d, Pose::rest(m));
  for (std::size_t i = 0; i < j.names.size(); ++i)
    EXPECT_LT((landmark(m, d, j.names[i]) - j.positions[i]).norm(), 1e-12) << j.names[i];
  for (const auto& w : d.world_from_segment) {
    EXPECT_LT((w.linear().transpose() * w.linear() - Eigen::Matrix3d::Identity()).norm(), 1e-12);
    EXPECT_NEAR(w.linear().determinant(), 1.0, 1e-12);
  }
  // Conventions: left side at +X, torso frame has X = +X_world and Z forward (-Y_world).
  EXPECT_GT(landmark(m, d, "left_wrist").x(), 0.3);
  const auto& chest = d.world_from_segment[m.segment_index("chest")];
  EXPECT_LT((chest.linear().col(0) - Vec3::UnitX()).norm(), 1e-12);
  EXPECT_LT((chest.linear().col(2) + Vec3::UnitY()).norm(), 1e-12);
  EXPECT_NEAR(landmark(m, d, "head_top").z(), 1.75, 1e-12);
}

TEST(kinematics, height_scales_everything) {
  const Model a = standard_human(1.75), b = standard_human(1.50);
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_NEAR(b.segments[k].solid.length, a.segments[k].solid.length * 1.5 / 1.75, 1e-9);
    EXPECT_NEAR(b.segments[k].solid.radii_base.x(), a.segments[k].solid.radii_base.x() * 1.5 / 1.75, 1e-9);
  }
  EXPECT_THROW(standard_human(-1.0), std::invalid_argument);
}

TEST(kinematics, hand_worked_elbow_and_knee_flexion) {
  const Model m = standard_human(1.75);
  Data d(m);
  Pose p = Pose::rest(m);
  // Elbow flexed 90 degrees: the forearm turns towards the front (-Y), keeping its length,
  // and stays perpendicular to the upper arm.
  p.rotations[m.segment_index("forearm.L")] = quat_exp(Vec3(M_PI / 2, 0, 0));
  // Knee flexed 90 degrees: the shin points backwards (+Y), horizontal.
  p.rotations[m.segment_index("shin.R")] = quat_exp(Vec3(M_PI / 2, 0, 0));
  forward_kinematics(m, d, p);
  const Vec3 elbow = landmark(m, d, "left_elbow"), wrist = landmark(m, d, "left_wrist");
  const Vec3 shoulder = landmark(m, d, "left_shoulder");
  EXPECT_NEAR((wrist - elbow).norm(), 0.26, 1e-9);
  EXPECT_NEAR((wrist - elbow).normalized().dot(Vec3(0, -1, 0)), 1.0, 1e-9);
  EXPECT_NEAR((wrist - elbow).dot(elbow - shoulder), 0.0, 1e-9);
  const Vec3 knee = landmark(m, d, "right_knee"), ankle = landmark(m, d, "right_ankle");
  EXPECT_LT((ankle - (knee + Vec3(0, 0.42, 0))).norm(), 1e-9);
  // Root: a quarter turn about the world Z at the root turns the whole body about the pelvis.
  Pose q = Pose::rest(m);
  q.rotations[0] = quat_exp(m.segments[0].parent_from_segment_rest.linear().transpose() * Vec3(0, 0, M_PI / 2));
  q.root_translation += Vec3(1, 2, 0);
  forward_kinematics(m, d, q);
  const Vec3 lw = landmark(m, d, "left_wrist");
  const HumanJoints j = standard_human_joints(1.75);
  Vec3 lw0 = Vec3::Zero(), pelvis0 = j.positions[0];
  for (std::size_t i = 0; i < j.names.size(); ++i)
    if (j.names[i] == "left_wrist") lw0 = j.positions[i];
  const Vec3 expected = pelvis0 + Vec3(1, 2, 0) + Eigen::AngleAxisd(M_PI / 2, Vec3::UnitZ()) * (lw0 - pelvis0);
  EXPECT_LT((lw - expected).norm(), 1e-12);
}

TEST(kinematics, integrate_difference_round_trip) {
  const Model m = standard_human(1.8);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 50; ++trial) {
    const Pose a = random_pose(m, rng);
    VecX qdot(m.nv);
    for (int i = 0; i < m.nv; ++i) qdot[i] = u(rng) * 1.2;
    const Pose b = integrate(m, a, qdot, 1.0);
    const VecX back = difference(m, a, b);
    EXPECT_LT((back - qdot).norm(), 1e-9) << "trial " << trial;
    // and the other way: integrate(a, difference(a, c)) == c
    const Pose c = random_pose(m, rng);
    const Pose c2 = integrate(m, a, difference(m, a, c), 1.0);
    for (std::size_t k = 0; k < m.size(); ++k) {
      if (m.segments[k].joint == JointType::Hinge) continue;  // c's hinge is on-axis already
      EXPECT_GT(std::abs(c2.rotations[k].dot(c.rotations[k])), 1.0 - 1e-12) << k;
    }
    EXPECT_LT((c2.root_translation - c.root_translation).norm(), 1e-12);
  }
}

TEST(kinematics, clamp_to_limits) {
  const Model m = standard_human();
  Pose p = Pose::rest(m);
  const int elbow = m.segment_index("forearm.R"), shoulder = m.segment_index("upper_arm.R");
  p.rotations[elbow] = quat_exp(Vec3(-1.0, 0, 0));         // hyperextended elbow
  p.rotations[shoulder] = quat_exp(Vec3(0.2, 2.5, 0.1));   // over-twisted shoulder
  clamp_to_limits(m, p);
  EXPECT_NEAR(quat_log(p.rotations[elbow]).x(), m.segments[elbow].lower_limit.x(), 1e-12);
  const Vec3 w = quat_log(p.rotations[shoulder]);
  EXPECT_NEAR(w.y(), m.segments[shoulder].upper_limit.y(), 1e-12);
  EXPECT_NEAR(w.x(), 0.2, 1e-12);
  // A pose inside the limits is untouched.
  Pose r = Pose::rest(m);
  clamp_to_limits(m, r);
  for (const Quat& q : r.rotations) EXPECT_NEAR(q.w(), 1.0, 1e-15);
}

TEST(kinematics, human_from_joints_t_pose_and_missing_joints) {
  // A T-posed, shorter skeleton given without head and toes: missing joints are filled from the
  // standard human fitted to the present ones, the present ones are reproduced exactly.
  HumanJoints j = standard_human_joints(1.6);
  HumanJoints t;
  for (std::size_t i = 0; i < j.names.size(); ++i) {
    const std::string& n = j.names[i];
    if (n == "head" || n.find("toe") != std::string::npos) continue;
    Vec3 p = j.positions[i] + Vec3(0.5, -1.0, 0.0);
    t.names.push_back(n);
    t.positions.push_back(p);
  }
  // T-pose arms along +-X
  auto set = [&](const std::string& n, const Vec3& p) {
    for (std::size_t i = 0; i < t.names.size(); ++i)
      if (t.names[i] == n) t.positions[i] = p;
  };
  const double sh = 1.42 * 1.6 / 1.75;
  const Vec3 o(0.5, -1.0, 0.0);
  set("left_elbow", o + Vec3(0.45, 0, sh));
  set("left_wrist", o + Vec3(0.70, 0, sh));
  set("right_elbow", o + Vec3(-0.45, 0, sh));
  const Model m = human_from_joints(t);
  Data d(m);
  forward_kinematics(m, d, Pose::rest(m));
  for (std::size_t i = 0; i < t.names.size(); ++i)
    EXPECT_LT((landmark(m, d, t.names[i]) - t.positions[i]).norm(), 1e-9) << t.names[i];
  EXPECT_NEAR(m.segments[m.segment_index("thigh.L")].solid.radii_base.x(), 0.085 * 1.6 / 1.75, 1e-6);
  const Vec3 toe = landmark(m, d, "left_toe");
  EXPECT_NEAR(toe.z(), 0.02 * 1.6 / 1.75, 1e-6);
  // Elbow hinge: still flexes forward in a T-pose.
  Pose p = Pose::rest(m);
  p.rotations[m.segment_index("forearm.L")] = quat_exp(Vec3(M_PI / 2, 0, 0));
  forward_kinematics(m, d, p);
  EXPECT_LT(landmark(m, d, "left_wrist").y() - landmark(m, d, "left_elbow").y(), -0.2);
  HumanJoints bad = t;
  bad.positions.pop_back();
  EXPECT_THROW(human_from_joints(bad), std::invalid_argument);
}

TEST(kinematics, bent_rest_elbow_sets_the_hinge_plane) {
  // A rest skeleton whose left elbow is bent 40 degrees upward-forward (out of the usual
  // sagittal plane): further flexion must stay in the plane of upper arm and forearm.
  HumanJoints j = standard_human_joints(1.75);
  auto at = [&](const std::string& n) -> Vec3& {
    for (std::size_t i = 0; i < j.names.size(); ++i)
      if (j.names[i] == n) return j.positions[i];
    throw std::runtime_error(n);
  };
  const Vec3 shoulder = at("left_shoulder"), elbow = at("left_elbow");
  const Vec3 u = (elbow - shoulder).normalized();
  const Vec3 side = Vec3(0.3, -1.0, 0.8).cross(u).cross(u).normalized() * -1.0;  // some direction _|_ u
  const double bend = 40.0 * M_PI / 180.0;
  const Vec3 f = std::cos(bend) * u + std::sin(bend) * side;
  at("left_wrist") = elbow + 0.26 * f;
  at("left_hand_tip") = elbow + 0.44 * f;
  const Model m = human_from_joints(j);
  Data d(m);
  Pose p = Pose::rest(m);
  p.rotations[m.segment_index("forearm.L")] = quat_exp(Vec3(0.7, 0, 0));
  forward_kinematics(m, d, p);
  const Vec3 e = landmark(m, d, "left_elbow"), w = landmark(m, d, "left_wrist");
  const Vec3 normal = u.cross(f).normalized();
  EXPECT_NEAR((w - e).normalized().dot(normal), 0.0, 1e-9);
  // and it bends further, not back: the angle to the upper arm grows by 0.7 rad
  EXPECT_NEAR(std::acos((w - e).normalized().dot(u)), bend + 0.7, 1e-9);
}

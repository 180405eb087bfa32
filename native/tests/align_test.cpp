// Alignment from 2D joints: a known pose projected to 2D is recovered.
#include "reenact/align.hpp"

#include <gtest/gtest.h>

#include <random>

#include "support/render_clip.hpp"

using namespace reenact;
using namespace reenact_test;

namespace {

Pose known_pose(const Model& m) {
  Pose p = Pose::rest(m);
  p.root_translation += Vec3(0.2, 0.3, 0.0);
  p.rotations[0] = quat_exp(Vec3(0, 0, 0.4));
  set_rotvec(m, p, "upper_arm.R", Vec3(0.9, 0.0, -0.3));
  set_rotvec(m, p, "forearm.R", Vec3(1.1, 0, 0));
  set_rotvec(m, p, "upper_arm.L", Vec3(-0.4, 0.2, 0.5));
  set_rotvec(m, p, "forearm.L", Vec3(0.5, 0, 0));
  set_rotvec(m, p, "thigh.R", Vec3(-0.6, 0, 0.1));
  set_rotvec(m, p, "shin.R", Vec3(0.9, 0, 0));
  set_rotvec(m, p, "thigh.L", Vec3(0.3, 0, 0));
  set_rotvec(m, p, "abdomen", Vec3(0.15, 0.1, 0));
  set_rotvec(m, p, "neck", Vec3(0.2, 0.3, 0));
  return p;
}

std::vector<JointObservation> observe(const Model& m, const Camera& cam, const Pose& p, double noise, unsigned seed) {
  Data d(m);
  forward_kinematics(m, d, p);
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0, noise);
  std::vector<JointObservation> obs;
  for (const Landmark& l : m.landmarks) {
    JointObservation o;
    o.segment = l.segment;
    o.p_segment = l.p_segment;
    o.pixel = cam.project(d.world_from_segment[l.segment] * l.p_segment) + Eigen::Vector2d(n(rng), n(rng));
    obs.push_back(o);
  }
  return obs;
}

// Mean 3D joint error; `across`: only the components across the view ray (camera looks along +Y).
double mean_joint_error_m(const Model& m, const Pose& a, const Pose& b, bool across = false) {
  Data da(m), db(m);
  forward_kinematics(m, da, a);
  forward_kinematics(m, db, b);
  Points3 e = landmark_positions(m, da) - landmark_positions(m, db);
  if (across) e.col(1).setZero();
  return e.rowwise().norm().mean();
}

}  // namespace

TEST(align, known_pose_is_recovered_from_its_2d_joints) {
  const Model m = standard_human(1.75);
  const Camera cam = look_at(Vec3(1.0, -4.0, 1.3), Vec3(0.2, 0.3, 0.95), 800, 640, 480);
  const Pose truth = known_pose(m);
  // An artist's rough starting pose: the truth disturbed by ~0.25 rad per joint, 9 cm off
  // (depth along the view ray is what one view cannot tell; the prior holds it near the start).
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0, 0.25 / std::sqrt(3.0));
  Pose start = truth;
  start.root_translation += Vec3(0.08, 0.0, 0.04);
  for (std::size_t k = 0; k < m.size(); ++k) start.rotations[k] = start.rotations[k] * quat_exp(Vec3(n(rng), n(rng), n(rng)));
  clamp_to_limits(m, start);
  const double before = mean_joint_error_m(m, start, truth);
  AlignSettings s;
  const AlignResult r = align_to_2d(m, cam, start, observe(m, cam, truth, 0.5, 7), s);
  const double after = mean_joint_error_m(m, r.pose, truth);
  const double across = mean_joint_error_m(m, r.pose, truth, true);
  std::printf("align: mean 3D joint error %.1f mm -> %.1f mm (%.1f mm across the view), reprojection %.2f px, %d iterations\n",
              before * 1e3, after * 1e3, across * 1e3, r.rms_px, r.iterations);
  if (getenv("REENACT_VERBOSE")) {
    Data da(m), db(m);
    forward_kinematics(m, da, r.pose);
    forward_kinematics(m, db, truth);
    const Points3 e = landmark_positions(m, da) - landmark_positions(m, db);
    for (std::size_t i = 0; i < m.landmarks.size(); ++i)
      std::printf("  %s %.0f %.0f %.0f mm\n", m.landmarks[i].name.c_str(), e(i, 0) * 1e3, e(i, 1) * 1e3, e(i, 2) * 1e3);
  }
  EXPECT_LT(r.rms_px, 1.5);
  // Along the view ray one image cannot tell (limbs tilted toward the camera trade against
  // distance); across it the joints must land.
  EXPECT_LT(across, 0.02);
  EXPECT_LT(after, 0.4 * before);
}

TEST(align, bone_lengths_stay_fixed_and_limits_hold) {
  const Model m = standard_human(1.75);
  const Camera cam = look_at(Vec3(0.0, -4.0, 1.2), Vec3(0, 0, 0.95), 800, 640, 480);
  Pose target = known_pose(m);
  std::vector<JointObservation> obs = observe(m, cam, target, 0.0, 1);
  // Pull the right wrist far away: the arm cannot stretch, the elbow cannot over-extend.
  for (JointObservation& o : obs)
    if (o.segment == m.segment_index("hand.R") && o.p_segment.norm() < 1e-9) o.pixel += Eigen::Vector2d(-150, 0), o.weight = 10;
  const AlignResult r = align_to_2d(m, cam, Pose::rest(m), obs);
  Data d0(m), d1(m);
  forward_kinematics(m, d0, Pose::rest(m));
  forward_kinematics(m, d1, r.pose);
  for (std::size_t k = 1; k < m.size(); ++k) {
    const int p = m.segments[k].parent;
    const double l0 = (d0.world_from_segment[k].translation() - d0.world_from_segment[p].translation()).norm();
    const double l1 = (d1.world_from_segment[k].translation() - d1.world_from_segment[p].translation()).norm();
    EXPECT_NEAR(l0, l1, 1e-9) << m.segments[k].name;
  }
  Pose clamped = r.pose;
  clamp_to_limits(m, clamped);
  EXPECT_LT(difference(m, clamped, r.pose).norm(), 1e-9);
}

TEST(align, bad_joints_are_reported) {
  const Model m = standard_human(1.75);
  const Camera cam = look_at(Vec3(0.0, -4.0, 1.2), Vec3(0, 0, 0.95), 800, 640, 480);
  std::vector<JointObservation> obs(1);
  obs[0].segment = 99;
  EXPECT_THROW(align_to_2d(m, cam, Pose::rest(m), obs), std::invalid_argument);
  obs[0].segment = 0;
  obs[0].pixel = Eigen::Vector2d(NAN, 1);
  EXPECT_THROW(align_to_2d(m, cam, Pose::rest(m), obs), std::invalid_argument);
  EXPECT_THROW(align_to_2d(m, cam, Pose::rest(m), {}), std::invalid_argument);
}

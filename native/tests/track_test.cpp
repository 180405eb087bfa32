// The per-frame estimate and whole-clip tracking on clips rendered here (textured solids moved
// by a known motion).
#include "reenact/track.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <iostream>

#include "support/render_clip.hpp"

using namespace reenact;
using namespace reenact_test;

namespace {

struct Scene {
  Model model = standard_human(1.75);
  Camera cam = look_at(Vec3(0.7, -3.4, 1.15), Vec3(0, 0, 0.95), 330, 320, 240);
};

// Right arm swings forward and across the torso (self-occlusion from this camera), elbow bends,
// the body drifts sideways and turns a little.
Pose arm_swing_pose(const Model& m, double t, double speed = 1.0) {
  Pose p = Pose::rest(m);
  const double s = speed * t;
  if (getenv("STATIC")) { p.root_translation += Vec3(0.012 * t, 0.0, 0);
    if (getenv("LEFT")) set_rotvec(m, p, "upper_arm.L", Vec3(-0.03 * s, 0, 0.02 * s));
    if (getenv("RIGHT")) set_rotvec(m, p, "upper_arm.R", Vec3(0.09 * s, 0.0, -0.03 * s));
    if (getenv("FORE")) set_rotvec(m, p, "forearm.R", Vec3(0.05 * s, 0, 0));
    return p; }
  p.root_translation += Vec3(0.012 * t, 0.004 * t, 0);
  p.rotations[0] = quat_exp(Vec3(0, 0, 0.01 * t));
  set_rotvec(m, p, "upper_arm.R", Vec3(0.09 * s, 0.0, -0.03 * s));
  set_rotvec(m, p, "forearm.R", Vec3(0.05 * s, 0, 0));
  set_rotvec(m, p, "upper_arm.L", Vec3(-0.03 * s, 0, 0.02 * s));
  set_rotvec(m, p, "thigh.L", Vec3(0.02 * s, 0, 0));
  return p;
}

}  // namespace

TEST(track, per_frame_estimate_recovers_arm_swing) {
  Scene sc;
  if (getenv("BIG")) sc.cam = look_at(Vec3(0.7, -3.4, 1.15), Vec3(0, 0, 0.95), 660, 640, 480);
  const int F = 16;
  std::vector<Pose> truth;
  for (int t = 0; t < F; ++t) truth.push_back(arm_swing_pose(sc.model, t));
  const std::string dir = temp_dir("track_swing");
  Clip clip(render_clip(dir, sc.model, truth, {sc.cam}));
  TrackInput in;
  in.model = &sc.model;
  in.clip = &clip;
  in.cameras = {sc.cam};
  in.keyframes[0] = truth[0];
  in.last_frame = F - 1;
  TrackSettings s;
  s.points_per_pixel = 0.25;
  if (getenv("IT")) s.iterations = atoi(getenv("IT"));
  if (getenv("PRIOR")) s.prior_weight = atof(getenv("PRIOR"));
  if (getenv("DECAY")) s.velocity_decay = atof(getenv("DECAY"));
  if (getenv("FLOOR")) s.robust_floor = atof(getenv("FLOOR"));
  if (getenv("LEV")) s.pyramid_levels = atoi(getenv("LEV"));
  const auto t0 = std::chrono::steady_clock::now();
  TrackResult r = track(in, s);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(r.status, TrackStatus::Ok) << r.error;
  ASSERT_EQ(r.frames_done, F);
  double worst = 0, zero = 0;
  for (int t = 1; t < F; ++t) {
    const double e = landmark_px_error(sc.model, sc.cam, r.poses[t], truth[t]);
    worst = std::max(worst, e);
    zero = std::max(zero, landmark_px_error(sc.model, sc.cam, truth[0], truth[t]));
    EXPECT_GT(r.points[t], 100) << t;
    if (getenv("REENACT_VERBOSE")) std::printf("  frame %d: %.2f px, %d points, residual %.4f\n", t, e, r.points[t], r.residual[t]);
  }
  if (getenv("REENACT_VERBOSE")) {
    Data da(sc.model), db(sc.model);
    forward_kinematics(sc.model, da, r.poses[F - 1]);
    forward_kinematics(sc.model, db, truth[F - 1]);
    const Points3 pa = landmark_positions(sc.model, da), pb = landmark_positions(sc.model, db);
    for (std::size_t i = 0; i < sc.model.landmarks.size(); ++i)
      std::printf("  %s %.2f px\n", sc.model.landmarks[i].name.c_str(),
                  (sc.cam.project(pa.row(i).transpose()) - sc.cam.project(pb.row(i).transpose())).norm());
    std::cout << "  dq " << difference(sc.model, truth[F - 1], r.poses[F - 1]).transpose() << "\n";
  }
  std::printf("arm swing: worst mean landmark error %.2f px (no tracking %.2f px), %.1f ms/frame, points %d\n", worst,
              zero, ms / F, r.points[F - 1]);
  EXPECT_LT(worst, 1.5);
  EXPECT_LT(worst, 0.2 * zero);
}

// The per-frame estimate and whole-clip tracking on clips rendered here (textured solids moved
// by a known motion).
#include "reenact/track.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <iostream>
#include <random>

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
  const int F = 16;
  std::vector<Pose> truth;
  for (int t = 0; t < F; ++t) truth.push_back(arm_swing_pose(sc.model, t));
  const std::string dir = temp_dir("track_swing");
  // These clips do not flicker; per-frame brightness normalisation (for old film) would only add
  // the small gain changes of a moving arm over the background.
  ClipOptions raw;
  raw.normalize = false;
  Clip clip(render_clip(dir, sc.model, truth, {sc.cam}), raw);
  TrackInput in;
  in.model = &sc.model;
  in.clip = &clip;
  in.cameras = {sc.cam};
  in.keyframes[0] = truth[0];
  in.last_frame = F - 1;
  TrackSettings s;
  s.points_per_pixel = 0.25;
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
  EXPECT_LT(worst, 2.0);
  EXPECT_LT(worst, 0.1 * zero);
}

namespace {

// A short clip of the arm swing, shared by the tests below.
struct SwingClip {
  Scene sc;
  std::vector<Pose> truth;
  std::string dir;
  explicit SwingClip(int F, const char* name, double speed = 1.0) {
    for (int t = 0; t < F; ++t) truth.push_back(arm_swing_pose(sc.model, t, speed));
    dir = temp_dir(name);
    render_clip(dir, sc.model, truth, {sc.cam});
  }
  std::string pattern() const { return dir + "/frame_%04d.pgm"; }
  TrackInput input(Clip& clip) const {
    TrackInput in;
    in.model = &sc.model;
    in.clip = &clip;
    in.cameras = {sc.cam};
    in.keyframes[0] = truth[0];
    in.last_frame = int(truth.size()) - 1;
    return in;
  }
};

TrackSettings test_settings() {
  TrackSettings s;
  s.points_per_pixel = 0.25;
  return s;
}

}  // namespace

TEST(track, fast_swing_across_the_torso) {
  // The right arm sweeps 0.27 rad per frame (the hand moves ~10 px per frame) in front of the
  // torso: self-occlusion and large motion at once.
  SwingClip c(10, "track_fast", 3.0);
  ClipOptions raw;
  raw.normalize = false;
  Clip clip(c.pattern(), raw);
  const TrackResult r = track(c.input(clip), test_settings());
  ASSERT_EQ(r.status, TrackStatus::Ok) << r.error;
  double worst = 0, moved = 0;
  for (int t = 1; t < 10; ++t) {
    worst = std::max(worst, landmark_px_error(c.sc.model, c.sc.cam, r.poses[t], c.truth[t]));
    moved = std::max(moved, landmark_px_error(c.sc.model, c.sc.cam, c.truth[t - 1], c.truth[t]));
  }
  std::printf("fast swing: worst mean landmark error %.2f px (largest mean motion per frame %.2f px)\n", worst, moved);
  EXPECT_LT(worst, 3.0);
}

TEST(track, cancel_stops_within_one_frame_and_returns_frames_done) {
  SwingClip c(12, "track_cancel");
  Clip clip(c.pattern());
  int calls = 0;
  const TrackResult r = track(c.input(clip), test_settings(), [&](int, double) { return ++calls < 3; });
  EXPECT_EQ(r.status, TrackStatus::Cancelled);
  EXPECT_EQ(calls, 3);                 // not asked again after saying stop
  EXPECT_EQ(r.frames_done, 1 + 3);     // the keyframe and the three frames reported
  for (int t = 0; t < 12; ++t) EXPECT_EQ(r.solved[t] != 0, t <= 3) << t;
  EXPECT_LT(landmark_px_error(c.sc.model, c.sc.cam, r.poses[3], c.truth[3]), 1.0);
}

TEST(track, corrupt_frame_is_reported_and_frames_before_it_kept) {
  SwingClip c(10, "track_corrupt");
  {  // frame 6 truncated
    std::ofstream f(frame_path(c.dir, 6), std::ios::binary | std::ios::trunc);
    f << "P5\n320 240\n255\n" << std::string(500, '\x40');
  }
  Clip clip(c.pattern());
  const TrackResult r = track(c.input(clip), test_settings());
  EXPECT_EQ(r.status, TrackStatus::Failed);
  EXPECT_NE(r.error.find("frame 6"), std::string::npos) << r.error;
  EXPECT_EQ(r.frames_done, 6);
  for (int t = 0; t < 6; ++t) EXPECT_TRUE(r.solved[t]) << t;
}

TEST(track, divergence_names_the_frame_and_keeps_solved_frames) {
  SwingClip c(10, "track_diverge");
  // From frame 7 on, the film is something else entirely (a splice): the residual explodes.
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  for (int t = 7; t < 10; ++t) {
    cv::Mat junk(240, 320, CV_32F);
    for (int y = 0; y < 240; ++y)
      for (int x = 0; x < 320; ++x) junk.at<float>(y, x) = u(rng);
    write_pgm(frame_path(c.dir, t), junk);
  }
  Clip clip(c.pattern());
  const TrackResult r = track(c.input(clip), test_settings());
  EXPECT_EQ(r.status, TrackStatus::Diverged);
  EXPECT_NE(r.error.find("frame 7"), std::string::npos) << r.error;
  for (int t = 0; t < 7; ++t) EXPECT_TRUE(r.solved[t]) << t;
  for (int t = 7; t < 10; ++t) EXPECT_FALSE(r.solved[t]) << t;
}

TEST(track, moving_camera_is_honoured) {
  // The body stands still; the camera dollies sideways and pans. Tracked with the per-frame
  // cameras the body must stay put; a static camera would see it move.
  Scene sc;
  const int F = 10;
  std::vector<Pose> truth(F, arm_swing_pose(sc.model, 0));
  std::vector<Camera> cams;
  for (int t = 0; t < F; ++t)
    cams.push_back(look_at(Vec3(0.7 + 0.03 * t, -3.4, 1.15 + 0.005 * t), Vec3(0.01 * t, 0, 0.95), 330, 320, 240));
  const std::string dir = temp_dir("track_camera");
  Clip clip(render_clip(dir, sc.model, truth, cams));
  TrackInput in;
  in.model = &sc.model;
  in.clip = &clip;
  in.cameras = cams;
  in.keyframes[0] = truth[0];
  in.last_frame = F - 1;
  const TrackResult r = track(in, test_settings());
  ASSERT_EQ(r.status, TrackStatus::Ok) << r.error;
  double worst = 0;
  for (int t = 1; t < F; ++t) worst = std::max(worst, landmark_px_error(sc.model, cams[t], r.poses[t], truth[t]));
  const double apparent = landmark_px_error(sc.model, cams[F - 1], truth[0], truth[0]) +
                          (cams[F - 1].project(Vec3(0, 0, 1)) - cams[0].project(Vec3(0, 0, 1))).norm();
  std::printf("moving camera: worst mean landmark error %.2f px (camera motion %.1f px)\n", worst, apparent);
  EXPECT_LT(worst, 1.0);
  EXPECT_LT((r.poses[F - 1].root_translation - truth[0].root_translation).norm(), 0.02);
}

TEST(track, bad_input_is_rejected_naming_the_argument) {
  SwingClip c(3, "track_bad");
  Clip clip(c.pattern());
  TrackInput in = c.input(clip);
  in.keyframes.clear();
  EXPECT_THROW(track(in, test_settings()), std::invalid_argument);
  in = c.input(clip);
  in.keyframes[50] = c.truth[0];
  try {
    track(in, test_settings());
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("frame 50"), std::string::npos) << e.what();
  }
  in = c.input(clip);
  in.cameras = {c.sc.cam, c.sc.cam};
  EXPECT_THROW(track(in, test_settings()), std::invalid_argument);
  in = c.input(clip);
  in.last_frame = 7;
  EXPECT_THROW(track(in, test_settings()), std::out_of_range);
}

TEST(track, small_segment_over_the_turn_limit_is_held_not_divergence) {
  // With a 0.03 rad limit the swinging right arm (0.095 rad per frame) is "too fast", but its
  // turn moves the hand only ~6 cm: the arm is held at the keyframe's rotation, the rest tracks.
  SwingClip c(6, "track_hold");
  ClipOptions raw;
  raw.normalize = false;
  Clip clip(c.pattern(), raw);
  TrackSettings s = test_settings();
  s.max_joint_step = 0.03;
  const TrackResult r = track(c.input(clip), s);
  ASSERT_EQ(r.status, TrackStatus::Ok) << r.error;
  EXPECT_EQ(r.frames_done, 6);
  const int arm = c.sc.model.segment_index("upper_arm.R");
  for (int t = 1; t < 6; ++t)
    EXPECT_LT(r.poses[t].rotations[arm].angularDistance(c.truth[0].rotations[arm]), 1e-9) << t;
}

TEST(track, big_segment_over_the_turn_limit_still_diverges) {
  // The same swing with a 3 cm jump bound: the upper arm's turn moves the hand too far.
  SwingClip c(6, "track_big_turn");
  ClipOptions raw;
  raw.normalize = false;
  Clip clip(c.pattern(), raw);
  TrackSettings s = test_settings();
  s.max_joint_step = 0.03;
  s.max_root_step = 0.03;
  const TrackResult r = track(c.input(clip), s);
  EXPECT_EQ(r.status, TrackStatus::Diverged);
  EXPECT_NE(r.error.find("frame 1: segment 'upper_arm.R' turned too far"), std::string::npos) << r.error;
}

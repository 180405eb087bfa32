// 2D detections fused with the gradient tracker (issue 17 part 2): a keypoint network's joints,
// noisy, with left/right swaps and gross outliers at some frames, on a clip rendered here.
#include "reenact/detections.hpp"
#include "reenact/track.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <random>

#include "support/render_clip.hpp"

using namespace reenact;
using namespace reenact_test;

namespace {

// A walk-like swing, fast enough (large steps between frames, as at 10-12 fps) that the image
// term alone drifts off: both arms and legs swing in opposition, the body moves and turns.
Pose stride(const Model& m, double t) {
  Pose p = Pose::rest(m);
  const double u = std::sin(2 * M_PI * t / 14), v = std::sin(M_PI * t / 20);
  p.root_translation += Vec3(0.025 * t, 0.01 * t, 0.01 * u);
  p.rotations[0] = quat_exp(Vec3(0, 0, 0.25 * v));
  set_rotvec(m, p, "upper_arm.R", Vec3(0.9 * u, 0, -0.2));
  set_rotvec(m, p, "forearm.R", Vec3(0.5 + 0.4 * u, 0, 0));
  set_rotvec(m, p, "upper_arm.L", Vec3(-0.9 * u, 0, 0.2));
  set_rotvec(m, p, "forearm.L", Vec3(0.5 - 0.4 * u, 0, 0));
  set_rotvec(m, p, "thigh.R", Vec3(-0.6 * u, 0, 0));
  set_rotvec(m, p, "shin.R", Vec3(0.3 + 0.3 * u, 0, 0));
  set_rotvec(m, p, "thigh.L", Vec3(0.6 * u, 0, 0));
  set_rotvec(m, p, "shin.L", Vec3(0.3 - 0.3 * u, 0, 0));
  return p;
}

struct Fixture {
  Model m = standard_human(1.75);
  Camera cam = look_at(Vec3(0.7, -3.4, 1.15), Vec3(0, 0, 0.95), 330, 320, 240);
  static constexpr int F = 21;
  std::vector<Pose> truth;
  std::vector<JointTrack2D> dets;            // one track per landmark, mirrors paired
  std::vector<int> swap_frames{4, 11, 17}, outlier_frames{7, 14};
  std::vector<std::vector<Eigen::Vector2d>> true_px;  // [frame][landmark]

  Fixture() {
    for (int t = 0; t < F; ++t) truth.push_back(stride(m, t));
    std::mt19937 rng(17);
    std::normal_distribution<double> noise(0, 2.0);
    for (const Landmark& l : m.landmarks) {
      JointTrack2D d;
      d.segment = l.segment;
      d.p_segment = l.p_segment;
      dets.push_back(d);
    }
    for (std::size_t a = 0; a < m.landmarks.size(); ++a) {
      const std::string& n = m.landmarks[a].name;
      if (n.rfind("left_", 0) == 0) {
        const int b = m.landmark_index("right_" + n.substr(5));
        if (b >= 0) dets[a].mirror = b, dets[b].mirror = int(a);
      }
    }
    Data d(m);
    for (int t = 0; t < F; ++t) {
      forward_kinematics(m, d, truth[t]);
      const Points3 P = landmark_positions(m, d);
      std::vector<Eigen::Vector2d> px;
      for (Eigen::Index i = 0; i < P.rows(); ++i) px.push_back(cam.project(P.row(i).transpose()));
      true_px.push_back(px);
      for (std::size_t i = 0; i < dets.size(); ++i) {
        dets[i].pixels[t] = px[i] + Eigen::Vector2d(noise(rng), noise(rng));
        dets[i].confidence[t] = 0.9;
      }
    }
    // The network swaps left and right (all limbs) at some frames...
    for (int t : swap_frames)
      for (std::size_t i = 0; i < dets.size(); ++i)
        if (dets[i].mirror > int(i)) std::swap(dets[i].pixels[t], dets[dets[i].mirror].pixels[t]);
    // ...and puts a third of the joints on something else at others (confidently).
    std::uniform_real_distribution<double> far(-70, 70);
    for (int t : outlier_frames)
      for (std::size_t i = 0; i < dets.size(); i += 3) {
        Eigen::Vector2d off(far(rng), far(rng));
        if (off.norm() < 40) off *= 40 / off.norm();
        dets[i].pixels[t] += off;
      }
  }

  // Mean landmark error of the detections themselves (as labelled) over frames 1..F-1.
  double detector_error() const {
    double e = 0;
    int n = 0;
    for (int t = 1; t < F; ++t)
      for (std::size_t i = 0; i < dets.size(); ++i) e += (dets[i].pixels.at(t) - true_px[t][i]).norm(), ++n;
    return e / n;
  }
  double error_at(const TrackResult& r, int t) const { return landmark_px_error(m, cam, r.poses[t], truth[t]); }
  double mean_error(const TrackResult& r) const {
    double e = 0;
    for (int t = 1; t < F; ++t) e += error_at(r, t) / (F - 1);
    return e;
  }
};

TrackResult run(const Fixture& fx, Clip& clip, bool with_dets, bool robust, bool two_keys) {
  TrackInput in;
  in.model = &fx.m;
  in.clip = &clip;
  in.cameras = {fx.cam};
  in.keyframes[0] = fx.truth[0];
  if (two_keys) in.keyframes[Fixture::F - 1] = fx.truth[Fixture::F - 1];
  in.last_frame = Fixture::F - 1;
  if (with_dets) in.detections = fx.dets;
  TrackSettings s;
  s.detection_robust = robust ? 1 : 0;
  return track(in, s);
}

}  // namespace

TEST(detection, labels_swapped_by_the_network_are_swapped_back) {
  const Fixture fx;
  Data d(fx.m);
  TrackSettings s;
  for (int t = 0; t < Fixture::F; ++t) {
    forward_kinematics(fx.m, d, fx.truth[t]);
    int swapped = 0, dropped = 0;
    const std::vector<int> src = resolve_detection_labels(fx.m, d, fx.cam, fx.dets, t, s, &swapped, &dropped);
    const bool swap_frame = std::count(fx.swap_frames.begin(), fx.swap_frames.end(), t) > 0;
    int swapped_limbs = 0;
    for (std::size_t i = 0; i < src.size(); ++i) swapped_limbs += src[i] >= 0 && src[i] != int(i);
    if (swap_frame) {
      // every far-apart left/right pair is swapped back (a pair close in the image fits both ways)
      EXPECT_GE(swapped, 4) << "frame " << t;
      for (std::size_t i = 0; i < src.size(); ++i) {
        if (src[i] >= 0) {
          EXPECT_LT((fx.dets[src[i]].pixels.at(t) - fx.true_px[t][i]).norm(), 10.0) << t << " " << i;
        }
      }
    } else if (std::count(fx.outlier_frames.begin(), fx.outlier_frames.end(), t) == 0) {
      EXPECT_EQ(swapped + dropped, 0) << "frame " << t;
    }
  }
}

TEST(detection, fused_beats_tracker_alone_and_the_detections_and_rejects_outliers) {
  const Fixture fx;
  Clip clip(render_clip(temp_dir("detection"), fx.m, fx.truth, {fx.cam}, 0.015));
  for (bool two_keys : {false, true}) {
    const TrackResult alone = run(fx, clip, false, true, two_keys);
    const TrackResult fused = run(fx, clip, true, true, two_keys);
    const TrackResult plain = run(fx, clip, true, false, two_keys);
    ASSERT_EQ(fused.status, TrackStatus::Ok) << fused.error;
    const double e_alone = alone.frames_done == Fixture::F ? fx.mean_error(alone) : 1e9;
    const bool plain_ok = plain.status == TrackStatus::Ok;
    const double e_fused = fx.mean_error(fused), e_plain = plain_ok ? fx.mean_error(plain) : 1e9,
                 e_det = fx.detector_error();
    double o_fused = 0, o_plain = 0, s_fused = 0;
    for (int t : fx.outlier_frames) o_fused += fx.error_at(fused, t) / 2, o_plain += fx.error_at(plain, t) / 2;
    for (int t : fx.swap_frames) s_fused += fx.error_at(fused, t) / 3;
    std::printf("%s: mean landmark error: tracker alone %.2f px (%s), detections %.2f px, fused %.2f px, "
                "fused without the robust loss %.2f px; at the outlier frames fused %.2f vs %.2f px; at the "
                "swapped frames fused %.2f px%s%s\n",
                two_keys ? "two keyframes (interval solve)" : "one keyframe (forward)", e_alone,
                status_name(alone.status), e_det, e_fused, e_plain, o_fused, o_plain, s_fused,
                plain_ok ? "" : "; without the robust loss: ", plain.error.c_str());
    EXPECT_LT(e_fused, 0.8 * e_alone);
    EXPECT_LT(e_fused, 0.8 * e_det);
    // outliers rejected, not averaged in; swaps undone (the fit there is like anywhere else)
    EXPECT_LT(o_fused, 2.0 * e_fused + 1.0);
    EXPECT_LT(s_fused, 2.0 * e_fused + 1.0);
    // without the robust loss, the outliers pull the fit off at their frames (or off course)
    EXPECT_TRUE(!plain_ok || o_plain > 1.5 * o_fused) << o_plain << " vs " << o_fused;
  }
}

// A network's steady bias (its joint convention is not the model's: every joint a few pixels
// off the same way): taken out by the detections' offsets at the interval's keyframes.
TEST(detection, offsets_at_the_keyframes_take_out_the_networks_bias) {
  Fixture fx;
  Clip clip(render_clip(temp_dir("detection_bias"), fx.m, fx.truth, {fx.cam}, 0.015));
  for (JointTrack2D& d : fx.dets)
    for (auto& p : d.pixels) p.second += Eigen::Vector2d(7.0, -5.0);
  double err[2];
  for (int on = 0; on < 2; ++on) {
    TrackInput in;
    in.model = &fx.m;
    in.clip = &clip;
    in.cameras = {fx.cam};
    in.keyframes[0] = fx.truth[0];
    in.keyframes[Fixture::F - 1] = fx.truth[Fixture::F - 1];
    in.detections = fx.dets;
    TrackSettings s;
    s.detection_weight = 300;
    s.detection_keyframe_offsets = on;
    const TrackResult r = track(in, s);
    ASSERT_EQ(r.status, TrackStatus::Ok) << r.error;
    err[on] = fx.mean_error(r);
  }
  std::printf("biased detections: fused %.2f px without the keyframe offsets, %.2f px with them\n", err[0], err[1]);
  EXPECT_LT(err[1], 0.7 * err[0]);
}

// A blank frame (a splice, a missing frame of old film) leaves the image term nothing to follow;
// with detections that frame is fitted to them and tracking goes on, frame by frame.
TEST(detection, a_frame_the_image_cannot_follow_falls_back_to_the_detections) {
  const Fixture fx;
  const std::string dir = temp_dir("detection_blank");
  render_clip(dir, fx.m, fx.truth, {fx.cam}, 0.015);
  const int blank = 9;
  write_pgm(frame_path(dir, blank), cv::Mat(fx.cam.height, fx.cam.width, CV_32F, cv::Scalar(0.3)));
  Clip clip(dir + "/frame_%04d.pgm");
  double at_blank[2], after[2];
  bool ok[2];
  for (int fallback = 0; fallback < 2; ++fallback) {
    TrackInput in;
    in.model = &fx.m;
    in.clip = &clip;
    in.cameras = {fx.cam};
    in.keyframes[0] = fx.truth[0];
    in.last_frame = Fixture::F - 1;
    in.detections = fx.dets;
    TrackSettings s;
    s.detection_weight = 300;
    s.detection_fallback_px = 3;
    s.detection_start = fallback;
    const TrackResult r = track(in, s);
    ok[fallback] = r.status == TrackStatus::Ok && r.frames_done == Fixture::F;
    at_blank[fallback] = r.solved[blank] ? fx.error_at(r, blank) : 1e9;
    after[fallback] = 0;
    for (int t = blank + 1; t < Fixture::F; ++t) after[fallback] += r.solved[t] ? fx.error_at(r, t) : 1e9;
    after[fallback] /= Fixture::F - blank - 1;
    std::printf("blank frame %d, fallback %s: %s %s, %d of %d frames; error at the blank frame %.2f px, after "
                "it %.2f px\n", blank, fallback ? "on" : "off", status_name(r.status), r.error.c_str(), r.frames_done,
                Fixture::F, at_blank[fallback], after[fallback]);
    if (fallback) {
      ASSERT_FALSE(r.warnings.empty());
      EXPECT_NE(r.warnings[0].find("fitted to the detections"), std::string::npos) << r.warnings[0];
    }
  }
  EXPECT_TRUE(ok[1]);
  EXPECT_LT(at_blank[1], 6.0);
  EXPECT_LT(at_blank[1], 0.5 * at_blank[0]);
  EXPECT_LT(after[1], 0.8 * fx.detector_error() + 1.0);
}

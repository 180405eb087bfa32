// Keyframe constraint (seed §3.1): both modes land on the keyframes; the full interval solve
// reduces the drift of forward tracking.
#include "reenact/interval.hpp"
#include "reenact/track.hpp"

#include <gtest/gtest.h>

#include <random>

#include "support/render_clip.hpp"

using namespace reenact;
using namespace reenact_test;

namespace {

// A punch-like swing out and back (interpolating the end keyframes misses it), the other arm
// and a leg moving, the body drifting and turning: forward tracking alone drifts.
Pose swing(const Model& m, double t, double T = 20) {
  Pose p = Pose::rest(m);
  const double u = std::sin(M_PI * t / T), v = std::sin(2 * M_PI * t / T);
  p.root_translation += Vec3(0.01 * t, 0.005 * t, 0.02 * u);
  p.rotations[0] = quat_exp(Vec3(0, 0, 0.15 * u));
  set_rotvec(m, p, "upper_arm.R", Vec3(1.4 * u, 0.0, -0.5 * u));
  set_rotvec(m, p, "forearm.R", Vec3(0.2 + 0.8 * u, 0, 0));
  set_rotvec(m, p, "upper_arm.L", Vec3(-0.4 * v, 0, 0.3 * u));
  set_rotvec(m, p, "thigh.L", Vec3(0.3 * v, 0, 0));
  set_rotvec(m, p, "shin.L", Vec3(0.1 + 0.3 * u, 0, 0));
  set_rotvec(m, p, "neck", Vec3(0.0, 0.2 * v, 0));
  return p;
}

// Mean over the first F frames of the per-frame landmark error against the truth.
double mean_landmark_error(const Model& m, const Camera& cam, const std::vector<Pose>& poses,
                           const std::vector<Pose>& truth, int F) {
  double e = 0;
  for (int t = 0; t < F; ++t) e += landmark_px_error(m, cam, poses[t], truth[t]) / F;
  return e;
}

// The keyframes' interpolation between truth[0] and truth[F - 1].
std::vector<Pose> interpolated(const Model& m, const std::vector<Pose>& truth, int F) {
  std::vector<Pose> out;
  for (int t = 0; t < F; ++t)
    out.push_back(integrate(m, truth[0], (double(t) / (F - 1)) * difference(m, truth[0], truth[F - 1])));
  return out;
}

struct TrackRun {
  std::vector<double> err;
  TrackResult r;
  double mean() const {
    double s = 0;
    for (double e : err) s += e;
    return s / err.size();
  }
};

}  // namespace

TEST(keyframe, block_banded_solver_matches_dense) {
  const int N = 7, n = 4, w = 2;
  std::mt19937 rng(5);
  std::normal_distribution<double> g(0, 1);
  MatX A = MatX::Zero(N * n, N * n);
  // Random band-structured SPD matrix: B^T B with B block-banded plus a diagonal.
  MatX B = MatX::Zero(N * n, N * n);
  for (int i = 0; i < N; ++i)
    for (int j = i; j <= std::min(N - 1, i + w / 2); ++j)
      for (int a = 0; a < n; ++a)
        for (int b = 0; b < n; ++b) B(i * n + a, j * n + b) = g(rng);
  A = B.transpose() * B + MatX::Identity(N * n, N * n);
  std::vector<std::vector<MatX>> blocks(w + 1, std::vector<MatX>(N));
  for (int k = 0; k <= w; ++k)
    for (int i = 0; i + k < N; ++i) blocks[k][i] = A.block(i * n, (i + k) * n, n, n);
  for (int i = 0; i < N; ++i)
    for (int j = i + w + 1; j < N; ++j) ASSERT_LT(A.block(i * n, j * n, n, n).norm(), 1e-12);
  VecX rhs(N * n);
  for (int i = 0; i < N * n; ++i) rhs[i] = g(rng);
  std::vector<VecX> gv(N), x;
  for (int i = 0; i < N; ++i) gv[i] = rhs.segment(i * n, n);
  ASSERT_TRUE(solve_block_banded(blocks, gv, x));
  const VecX ref = A.ldlt().solve(rhs);
  for (int i = 0; i < N; ++i) EXPECT_LT((x[i] - ref.segment(i * n, n)).norm(), 1e-9);
}

TEST(keyframe, full_mode_lands_on_keyframes_and_beats_forward_and_paper) {
  const Model m = standard_human(1.75);
  const Camera cam = look_at(Vec3(0.7, -3.4, 1.15), Vec3(0, 0, 0.95), 330, 320, 240);
  const int F = 21;
  std::vector<Pose> truth;
  for (int t = 0; t < F; ++t) truth.push_back(swing(m, t));
  Clip clip(render_clip(temp_dir("keyframe"), m, truth, {cam}, 0.015));
  auto run = [&](bool keys, KeyframeMode mode) {
    TrackInput in;
    in.model = &m;
    in.clip = &clip;
    in.cameras = {cam};
    in.keyframes[0] = truth[0];
    if (keys) in.keyframes[F - 1] = truth[F - 1];
    in.last_frame = F - 1;
    TrackSettings s;
    s.points_per_pixel = 0.25;
    s.mode = mode;
    TrackRun out;
    out.r = track(in, s);
    for (int t = 0; t < F; ++t) out.err.push_back(landmark_px_error(m, cam, out.r.poses[t], truth[t]));
    return out;
  };
  const TrackRun fwd = run(false, KeyframeMode::Full), full = run(true, KeyframeMode::Full),
            paper = run(true, KeyframeMode::Paper);
  ASSERT_EQ(fwd.r.status, TrackStatus::Ok) << fwd.r.error;
  ASSERT_EQ(full.r.status, TrackStatus::Ok) << full.r.error;
  ASSERT_EQ(paper.r.status, TrackStatus::Ok) << paper.r.error;
  double interp = 0;
  for (int t = 0; t < F; ++t)
    interp += landmark_px_error(m, cam, integrate(m, truth[0], (double(t) / (F - 1)) * difference(m, truth[0], truth[F - 1])),
                                truth[t]) / F;
  std::printf("mean landmark error: interpolation %.2f px, forward %.2f px, paper %.2f px, full %.2f px "
              "(last frame: forward %.2f, paper %.2f, full %.2f)\n",
              interp, fwd.mean(), paper.mean(), full.mean(), fwd.err.back(), paper.err.back(), full.err.back());
  if (getenv("REENACT_VERBOSE"))
    for (int t = 0; t < F; ++t) std::printf("  %d: fwd %.2f paper %.2f full %.2f\n", t, fwd.err[t], paper.err[t], full.err[t]);
  // Keyframes land exactly.
  EXPECT_LT(difference(m, full.r.poses[F - 1], truth[F - 1]).norm(), 1e-9);
  EXPECT_LT(difference(m, paper.r.poses[F - 1], truth[F - 1]).norm(), 1e-9);
  EXPECT_LT(difference(m, full.r.poses[0], truth[0]).norm(), 1e-9);
  // Drift: the full solve is better than tracking forward alone and than the paper's method.
  EXPECT_LT(full.mean(), 0.8 * fwd.mean());
  EXPECT_LT(full.mean(), paper.mean());
  EXPECT_LT(full.mean(), 0.5 * interp);
  for (int t = 1; t + 1 < F; ++t) EXPECT_GT(full.r.points[t], 50) << t;
}

TEST(keyframe, weighted_keyframes_pull_toward_the_keyframe) {
  const Model m = standard_human(1.75);
  const Camera cam = look_at(Vec3(0.7, -3.4, 1.15), Vec3(0, 0, 0.95), 330, 320, 240);
  const int F = 9;
  std::vector<Pose> truth;
  for (int t = 0; t < F; ++t) truth.push_back(swing(m, t));
  Clip clip(render_clip(temp_dir("keyframe_w"), m, truth, {cam}, 0.0));
  // The end keyframe is deliberately off by 0.2 rad at the elbow: a weighted keyframe is a pull,
  // not an equality, so the image keeps part of its say.
  Pose wrong = truth[F - 1];
  wrong.rotations[m.segment_index("forearm.R")] = wrong.rotations[m.segment_index("forearm.R")] * quat_exp(Vec3(0.2, 0, 0));
  TrackInput in;
  in.model = &m;
  in.clip = &clip;
  in.cameras = {cam};
  in.keyframes[0] = truth[0];
  in.keyframes[F - 1] = wrong;
  TrackSettings s;
  s.points_per_pixel = 0.25;
  s.keyframe_weight = 1e-2;
  FrameTracker tracker(m, s);
  const Stretch st = solve_interval_full(in, s, tracker, 0, F - 1, truth[0], wrong, nullptr, {});
  ASSERT_EQ(int(st.poses.size()), F);
  const double to_key = difference(m, st.poses[F - 1], wrong).norm();
  const double to_truth = difference(m, st.poses[F - 1], truth[F - 1]).norm();
  std::printf("weighted keyframe: %.3f rad from the keyframe, %.3f from the truth\n", to_key, to_truth);
  EXPECT_GT(to_key, 1e-3);     // not an equality...
  EXPECT_LT(to_key, to_truth);  // ...but a pull toward the keyframe
}

// A starting pass that diverges must not cost the interval: the keyframes' interpolation stands
// in for the frames it did not reach, the joint solve refines them, and the trouble is reported
// as a warning, not as lost frames. The same with the interpolation as the only start.
TEST(keyframe, diverged_start_falls_back_to_interpolation_and_is_refined) {
  const Model m = standard_human(1.75);
  const Camera cam = look_at(Vec3(0.7, -3.4, 1.15), Vec3(0, 0, 0.95), 330, 320, 240);
  const int F = 11;
  std::vector<Pose> truth;
  for (int t = 0; t < F; ++t) truth.push_back(swing(m, t, 10));
  Clip clip(render_clip(temp_dir("keyframe_fallback"), m, truth, {cam}, 0.01));
  TrackInput in;
  in.model = &m;
  in.clip = &clip;
  in.cameras = {cam};
  in.keyframes[0] = truth[0];
  in.keyframes[F - 1] = truth[F - 1];
  auto mean_err = [&](const std::vector<Pose>& poses) { return mean_landmark_error(m, cam, poses, truth, F); };
  const std::vector<Pose> interp = interpolated(m, truth, F);
  TrackSettings s;
  s.points_per_pixel = 0.25;
  s.max_root_step = 1e-4;  // every frame-to-frame step now counts as divergence...
  s.keyframe_step_factor = 0;  // ...whatever the keyframes imply
  const TrackResult diverged = track(in, s);
  s.max_root_step = 0.5;
  s.keyframe_step_factor = TrackSettings().keyframe_step_factor;
  s.interval_start = IntervalStart::Interpolate;
  const TrackResult from_keys = track(in, s);
  s.interval_start = IntervalStart::Track;
  const TrackResult tracked = track(in, s);
  s.interval_start = IntervalStart::Auto;  // both starts, the one the images agree with kept
  const TrackResult both = track(in, s);
  for (const TrackResult* r : {&diverged, &from_keys, &tracked, &both}) {
    ASSERT_EQ(r->status, TrackStatus::Ok) << r->error;
    ASSERT_EQ(int(r->poses.size()), F);
    for (int t = 0; t < F; ++t) EXPECT_TRUE(r->solved[t]) << t;
    EXPECT_LT(difference(m, r->poses[F - 1], truth[F - 1]).norm(), 1e-9);
  }
  ASSERT_EQ(diverged.warnings.size(), 1u);
  EXPECT_NE(diverged.warnings[0].find("diverged at frame 1"), std::string::npos) << diverged.warnings[0];
  EXPECT_TRUE(from_keys.warnings.empty());
  const double e_interp = mean_err(interp), e_div = mean_err(diverged.poses), e_keys = mean_err(from_keys.poses);
  std::printf("mean landmark error: interpolation %.2f px, diverged start %.2f px, interpolated start %.2f px\n",
              e_interp, e_div, e_keys);
  EXPECT_LT(e_div, 0.6 * e_interp);
  EXPECT_LT(e_keys, 0.6 * e_interp);
  const double e_track = mean_err(tracked.poses), e_both = mean_err(both.poses);
  std::printf("tracked start %.2f px, auto %.2f px\n", e_track, e_both);
  // Auto keeps one of the two solves whole (the one with the lower image cost: here the tracked
  // start, which fits the texture better though its joints are farther off: the image cost is
  // what the tracker can see, not the truth)
  EXPECT_TRUE(e_both == e_track || e_both == e_keys) << e_both;
}

namespace {

// A dark, untextured figure crossing a light, smooth ground: the kind of footage the outline
// term is for (the brightness-constancy rows see little more than the outline).
cv::Mat render_dark_figure(const Model& m, const Pose& pose, const Camera& cam) {
  Data d(m);
  forward_kinematics(m, d, pose);
  BodyRaster raster(m, 32);
  raster.render(m, d, cam);
  cv::Mat img(cam.height, cam.width, CV_32F);
  for (int y = 0; y < cam.height; ++y)
    for (int x = 0; x < cam.width; ++x)
      img.at<float>(y, x) = raster.label_at(x, y) >= 0 ? 0.12f + 0.02f * float(raster.label_at(x, y) % 3)
                                                        : float(0.7 + 0.05 * std::sin(x / 11.0) * std::cos(y / 17.0));
  cv::GaussianBlur(img, img, cv::Size(0, 0), 0.7);
  return img;
}

}  // namespace

TEST(keyframe, clean_plate_and_foreground_of_a_static_camera) {
  const Model m = standard_human(1.75);
  const Camera cam = look_at(Vec3(0, -6, 1.2), Vec3(0, 0, 0.95), 300, 320, 240);
  std::vector<cv::Mat> frames;
  std::vector<Pose> poses;
  for (int t = 0; t < 15; ++t) {
    Pose p = Pose::rest(m);
    p.root_translation.x() += -1.4 + 0.2 * t;  // walks across: each pixel shows the ground most of the time
    poses.push_back(p);
    frames.push_back(render_dark_figure(m, p, cam));
  }
  const std::string path = write_sequence(temp_dir("foreground"), frames);
  ClipOptions o;
  o.foreground = true;
  o.plate_frames = 15;
  Clip fg(path, o);
  double lo = 1;
  cv::minMaxLoc(fg.plate(), &lo);
  EXPECT_GT(lo, 0.6);  // the plate is the ground alone, nowhere the figure's dark grey
  Data d(m);
  forward_kinematics(m, d, poses[7]);
  const cv::Mat g = fg.grey(7);
  const Eigen::Vector2d c = cam.project(d.world_from_segment[m.segment_index("chest")].translation());
  EXPECT_GT(g.at<float>(int(c.y()), int(c.x())), 0.95f);
  EXPECT_LT(g.at<float>(int(c.y()), int(c.x()) + 60), 0.05f);
  o.plate_frames = 2;
  EXPECT_THROW(Clip(path, o), std::invalid_argument);
}

// The outline term on that figure swinging an arm between keyframes 8 frames apart.
TEST(keyframe, outline_term_tracks_a_dark_figure) {
  const Model m = standard_human(1.75);
  const Camera cam = look_at(Vec3(0.5, -4.5, 1.2), Vec3(0, 0, 0.95), 330, 320, 240);
  const int F = 9, P = 21;
  std::vector<Pose> truth;
  std::vector<cv::Mat> frames;
  for (int t = 0; t < P; ++t) {
    Pose p = swing(m, t, 8);
    p.root_translation.x() += -1.2 + 0.12 * t;
    truth.push_back(p);
    frames.push_back(render_dark_figure(m, p, cam));
  }
  const std::string path = write_sequence(temp_dir("outline"), frames);
  Clip clip(path);
  ClipOptions o;
  o.foreground = true;
  o.plate_frames = P;
  Clip fg(path, o);
  TrackInput in;
  in.model = &m;
  in.clip = &clip;
  in.cameras = {cam};
  in.keyframes[0] = truth[0];
  in.keyframes[F - 1] = truth[F - 1];
  TrackSettings s;
  s.points_per_pixel = 0.25;
  s.interval_start = IntervalStart::Interpolate;
  auto mean_err = [&](const std::vector<Pose>& poses) { return mean_landmark_error(m, cam, poses, truth, F); };
  const std::vector<Pose> interp = interpolated(m, truth, F);
  const TrackResult plain = track(in, s);
  in.silhouette = &fg;
  const TrackResult outlined = track(in, s);
  ASSERT_EQ(plain.status, TrackStatus::Ok) << plain.error;
  ASSERT_EQ(outlined.status, TrackStatus::Ok) << outlined.error;
  const double e_i = mean_err(interp), e_p = mean_err(plain.poses), e_o = mean_err(outlined.poses);
  std::printf("dark figure: interpolation %.2f px, photometric %.2f px, with the outline %.2f px\n", e_i, e_p, e_o);
  // brightness constancy alone gains nothing on it; its outline does
  EXPECT_LT(e_o, 0.75 * e_p);
  EXPECT_LT(e_o, 0.75 * e_i);
  EXPECT_LT(difference(m, outlined.poses[F - 1], truth[F - 1]).norm(), 1e-9);
}

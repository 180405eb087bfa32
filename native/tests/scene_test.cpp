// Scene constraints (seed §3.2, eq. 14): rows d^T qdot = c on a model point's position or
// velocity, hard (null space) or weighted, inside the tracker.
#include "reenact/scene_constraints.hpp"
#include "reenact/track.hpp"

#include <gtest/gtest.h>

#include <random>

#include "support/render_clip.hpp"

using namespace reenact;
using namespace reenact_test;

TEST(scene_constraint, null_space_solution_meets_the_rows_and_is_optimal) {
  std::mt19937 rng(2);
  std::normal_distribution<double> g(0, 1);
  const int n = 9, k = 3;
  MatX M(n, n), D(k, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) M(i, j) = g(rng);
  for (int i = 0; i < k; ++i)
    for (int j = 0; j < n; ++j) D(i, j) = g(rng);
  const MatX H = M.transpose() * M + MatX::Identity(n, n);
  VecX b(n), e(k);
  for (int i = 0; i < n; ++i) b[i] = g(rng);
  for (int i = 0; i < k; ++i) e[i] = g(rng);
  const VecX x = solve_equality_constrained(H, b, D, e);
  EXPECT_LT((D * x - e).norm(), 1e-9);
  // KKT: H x - b lies in the row space of D.
  const VecX r = H * x - b;
  const VecX mu = D.transpose().colPivHouseholderQr().solve(r);
  EXPECT_LT((D.transpose() * mu - r).norm(), 1e-8);
}

namespace {

struct Walk {
  Model m = standard_human(1.75);
  Camera cam = look_at(Vec3(0.3, -3.6, 1.0), Vec3(0.2, 0, 0.8), 330, 320, 240);
};

// A sway across the image (+X) on a straight path (pelvis y constant): the left foot stays
// planted on the floor (the leg leans, the knee flexes), the right leg and the arms swing.
Pose walk_pose(const Model& m, double t) {
  Pose p = Pose::rest(m);
  const double ph = 0.35 * t;
  p.root_translation += Vec3(0.004 * t, 0.0, 0.0);
  set_rotvec(m, p, "thigh.L", Vec3(0.2, 0, 0));
  set_rotvec(m, p, "shin.L", Vec3(0.3, 0, 0));
  set_rotvec(m, p, "thigh.R", Vec3(-0.3 * std::sin(ph), 0, 0));
  set_rotvec(m, p, "shin.R", Vec3(0.3 + 0.3 * std::sin(ph), 0, 0));
  set_rotvec(m, p, "upper_arm.L", Vec3(-0.3 * std::sin(ph), 0, 0));
  set_rotvec(m, p, "upper_arm.R", Vec3(0.3 * std::sin(ph), 0, 0));
  return p;
}

TrackResult track_walk(const Walk& w, Clip& clip, const Pose& start, int F, std::vector<SceneConstraint> cons) {
  TrackInput in;
  in.model = &w.m;
  in.clip = &clip;
  in.cameras = {w.cam};
  in.keyframes[0] = start;
  in.last_frame = F - 1;
  in.scene_constraints = std::move(cons);
  TrackSettings s;
  s.points_per_pixel = 0.25;
  return track(in, s);
}

}  // namespace

TEST(scene_constraint, floor_holds_a_foot_and_straight_walk_zeroes_lateral_velocity) {
  Walk w;
  const int F = 14;
  std::vector<Pose> truth;
  for (int t = 0; t < F; ++t) truth.push_back(walk_pose(w.m, t));
  // Film-like noise makes the unconstrained track wander in depth (the lateral direction of this
  // camera, looking along +Y) and the feet float.
  Clip clip(render_clip(temp_dir("scene_walk"), w.m, truth, {w.cam}, 0.03));
  const int ankle = w.m.landmark_index("left_ankle");
  ASSERT_GE(ankle, 0);
  const Landmark& la = w.m.landmarks[ankle];
  Data d0(w.m);
  forward_kinematics(w.m, d0, truth[0]);
  const double floor_z = (d0.world_from_segment[la.segment] * la.p_segment).z();

  SceneConstraint floor;
  floor.name = "left foot on the floor";
  floor.segment = la.segment;
  floor.p_segment = la.p_segment;
  floor.quantity = SceneQuantity::Position;
  floor.normal = Vec3::UnitZ();
  floor.offset = floor_z;
  SceneConstraint straight;
  straight.name = "pelvis walks straight along +X";
  straight.segment = 0;
  straight.quantity = SceneQuantity::Velocity;
  straight.normal = Vec3::UnitY();
  straight.offset = 0.0;

  const TrackResult free = track_walk(w, clip, truth[0], F, {});
  const TrackResult hard = track_walk(w, clip, truth[0], F, {floor, straight});
  SceneConstraint floor_w = floor, straight_w = straight;
  floor_w.weight = straight_w.weight = 1.0;
  const TrackResult soft = track_walk(w, clip, truth[0], F, {floor_w, straight_w});
  ASSERT_EQ(free.status, TrackStatus::Ok) << free.error;
  ASSERT_EQ(hard.status, TrackStatus::Ok) << hard.error;
  ASSERT_EQ(soft.status, TrackStatus::Ok) << soft.error;
  auto stats = [&](const TrackResult& r, double& foot, double& lateral) {
    foot = lateral = 0;
    Data d(w.m);
    for (int t = 1; t < F; ++t) {
      forward_kinematics(w.m, d, r.poses[t]);
      foot = std::max(foot, std::abs((d.world_from_segment[la.segment] * la.p_segment).z() - floor_z));
      if (getenv("REENACT_VERBOSE"))
        std::printf("  %d foot %.2f mm\n", t, 1e3 * ((d.world_from_segment[la.segment] * la.p_segment).z() - floor_z));
      lateral = std::max(lateral, std::abs(r.poses[t].root_translation.y() - r.poses[t - 1].root_translation.y()));
    }
  };
  double foot_free, lat_free, foot_hard, lat_hard, foot_soft, lat_soft;
  stats(free, foot_free, lat_free);
  stats(hard, foot_hard, lat_hard);
  stats(soft, foot_soft, lat_soft);
  std::printf("foot height error max: free %.1f mm, hard %.2f mm, weighted %.1f mm; lateral pelvis velocity max: "
              "free %.2f mm/frame, hard %.3f, weighted %.2f\n",
              foot_free * 1e3, foot_hard * 1e3, foot_soft * 1e3, lat_free * 1e3, lat_hard * 1e3, lat_soft * 1e3);
  EXPECT_LT(foot_hard, 1e-3);
  EXPECT_LT(lat_hard, 1e-4);
  EXPECT_LT(foot_soft, foot_free);
  EXPECT_LT(lat_soft, lat_free);
  // The constrained track still follows the image.
  double err = 0;
  for (int t = 0; t < F; ++t) err += landmark_px_error(w.m, w.cam, hard.poses[t], truth[t]) / F;
  EXPECT_LT(err, 2.0);
}

TEST(scene_constraint, bad_constraints_are_rejected_with_their_name) {
  const Model m = standard_human(1.75);
  SceneConstraint c;
  c.name = "floor";
  c.normal = Vec3::Zero();
  try {
    validate(c, m);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("floor"), std::string::npos);
  }
  c.normal = Vec3::UnitZ();
  c.segment = 100;
  EXPECT_THROW(validate(c, m), std::invalid_argument);
}

// Swept-sphere distances: exact segment-segment closest points, signs, and the two-actor matrix.
#include <gtest/gtest.h>

#include <random>

#include "reenact/collision.hpp"

using namespace reenact;

namespace {

// Reference: distance from p(s) to segment q is convex in s, so a ternary search finds the
// minimum independently of the closed-form clamping logic under test.
double reference_segment_distance(const Vec3& p0, const Vec3& p1, const Vec3& q0, const Vec3& q1) {
  auto f = [&](double s) {
    const Vec3 p = p0 + (p1 - p0) * s;
    const Vec3 d = q1 - q0;
    const double t = d.squaredNorm() > 0 ? std::clamp((p - q0).dot(d) / d.squaredNorm(), 0.0, 1.0) : 0.0;
    return (p - (q0 + t * d)).norm();
  };
  double lo = 0, hi = 1;
  for (int i = 0; i < 200; ++i) {
    const double m1 = lo + (hi - lo) / 3, m2 = hi - (hi - lo) / 3;
    if (f(m1) < f(m2)) hi = m2; else lo = m1;
  }
  return std::min({f(0.5 * (lo + hi)), f(0.0), f(1.0)});
}

}  // namespace

TEST(collision, segment_closest_points_match_reference_search) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int trial = 0; trial < 300; ++trial) {
    Vec3 p0(u(rng), u(rng), u(rng)), p1(u(rng), u(rng), u(rng)), q0(u(rng), u(rng), u(rng)), q1(u(rng), u(rng), u(rng));
    if (trial % 5 == 1) q1 = q0 + (p1 - p0) * 0.7;  // parallel
    if (trial % 5 == 2) p1 = p0;                    // point vs segment
    if (trial % 5 == 3) q1 = q0;
    double s, t;
    closest_points_segments(p0, p1, q0, q1, s, t);
    EXPECT_GE(s, 0.0);
    EXPECT_LE(s, 1.0);
    EXPECT_GE(t, 0.0);
    EXPECT_LE(t, 1.0);
    const double d = ((p0 + s * (p1 - p0)) - (q0 + t * (q1 - q0))).norm();
    const double ref = reference_segment_distance(p0, p1, q0, q1);
    EXPECT_NEAR(d, ref, 1e-9) << trial;
  }
}

TEST(collision, capsules_signed_distance) {
  Solid c;
  c.type = SolidType::Capsule;
  c.length = 1.0;
  c.radii_base = c.radii_tip = {0.1, 0.1};
  Isometry3 A = Isometry3::Identity(), B = Isometry3::Identity();
  B.translation() = Vec3(0.5, 0, 0);  // parallel, axes 0.5 apart
  EXPECT_NEAR(solid_distance(c, A, c, B), 0.3, 1e-12);
  B.translation() = Vec3(0.15, 0, 0);  // overlapping by 5 cm
  EXPECT_NEAR(solid_distance(c, A, c, B), -0.05, 1e-12);
  // Crossed at right angles, axis distance 0.25 (B's axis along X through y = 0.5).
  B.linear() = Eigen::AngleAxisd(M_PI / 2, Vec3::UnitZ()).toRotationMatrix();
  B.translation() = Vec3(0.5, 0.5, 0.25);
  Vec3 ca, cb;
  EXPECT_NEAR(solid_distance(c, A, c, B, &ca, &cb), 0.05, 1e-12);
  EXPECT_NEAR((cb - ca).norm(), 0.05, 1e-12);
  // End to end along Y: capsules span [0, length], so touching when 1.0 apart.
  B = Isometry3::Identity();
  B.translation() = Vec3(0, 1.0, 0);
  EXPECT_NEAR(solid_distance(c, A, c, B), 0.0, 1e-12);
  EXPECT_NEAR(point_solid_distance(Vec3(0, 0.5, 0.3), c, A), 0.2, 1e-12);
  EXPECT_NEAR(point_solid_distance(Vec3(0, 0.5, 0.0), c, A), -0.1, 1e-12);
}

TEST(collision, two_actors_interference) {
  const Model a = standard_human(1.75), b = standard_human(1.6);
  Data da(a), db(b);
  Pose pa = Pose::rest(a), pb = Pose::rest(b);
  pb.root_translation += Vec3(3.0, 0, 0);
  forward_kinematics(a, da, pa);
  forward_kinematics(b, db, pb);
  MatX d;
  body_distances(a, da, b, db, d);
  ASSERT_EQ(d.rows(), 17);
  ASSERT_EQ(d.cols(), 17);
  EXPECT_GT(d.minCoeff(), 1.0);  // 3 m apart, arms 0.7 m out each side
  pb.root_translation = pa.root_translation + Vec3(0.0, -0.22, 0);  // B right in front of A
  forward_kinematics(b, db, pb);
  body_distances(a, da, b, db, d);
  Eigen::Index i, j;
  const double worst = d.minCoeff(&i, &j);
  EXPECT_LT(worst, 0.0) << "torsos 22 cm apart must interpenetrate";
  // The same numbers from solid_distance.
  EXPECT_NEAR(solid_distance(a.segments[i].solid, da.world_from_segment[i], b.segments[j].solid,
                             db.world_from_segment[j]),
              worst, 1e-15);
}

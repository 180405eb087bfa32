// Analytic Jacobians (seed eq. 7, eq. 2, eq. 5/8) against central finite differences through
// integrate(), the same manifold step the tracker takes.
#include <gtest/gtest.h>

#include <cstdio>
#include <random>

#include "reenact/body.hpp"
#include "reenact/kinematics.hpp"
#include "reenact/camera.hpp"

using namespace reenact;

namespace {

double g_worst = 0.0;  // largest |analytic - numeric| seen, printed by the last test

Pose random_pose(const Model& model, std::mt19937& rng, double scale) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Pose p = Pose::rest(model);
  p.root_translation += Vec3(u(rng), u(rng), u(rng));
  for (std::size_t k = 0; k < model.size(); ++k) {
    const Segment& s = model.segments[k];
    if (s.joint == JointType::Hinge)
      p.rotations[k] = quat_exp(s.hinge_axis * (u(rng) * scale * 2.0));
    else
      p.rotations[k] = quat_exp(Vec3(u(rng), u(rng), u(rng)) * scale);
  }
  return p;
}

// A pose with every joint pushed to a corner of its limit box (the place a wrong column hides
// behind a coincidence least often, and where clamping happens during tracking).
Pose limit_pose(const Model& model, std::mt19937& rng) {
  std::bernoulli_distribution coin(0.5);
  Pose p = Pose::rest(model);
  for (std::size_t k = 1; k < model.size(); ++k) {
    const Segment& s = model.segments[k];
    Vec3 w;
    for (int i = 0; i < 3; ++i) w[i] = coin(rng) ? s.lower_limit[i] : s.upper_limit[i];
    if (s.joint == JointType::Hinge) w = s.hinge_axis * w[0];
    p.rotations[k] = quat_exp(w * 0.999);
  }
  return p;
}

// A point on segment k's solid surface (or inside it), in the segment frame.
Vec3 point_on_solid(const Solid& s, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double t = u(rng), phi = 2 * M_PI * u(rng);
  const Eigen::Vector2d r = (1 - t) * s.radii_base + t * s.radii_tip;
  return Vec3(r.x() * std::cos(phi), t * s.length, r.y() * std::sin(phi));
}

MatX numeric_jacobian(const Model& m, const Pose& pose, int seg, const Vec3& p_seg) {
  const double h = 1e-6;
  MatX J(3, m.nv);
  Data d(m);
  for (int i = 0; i < m.nv; ++i) {
    VecX e = VecX::Zero(m.nv);
    e[i] = h;
    forward_kinematics(m, d, integrate(m, pose, e));
    const Vec3 a = d.world_from_segment[seg] * p_seg;
    forward_kinematics(m, d, integrate(m, pose, -e));
    const Vec3 b = d.world_from_segment[seg] * p_seg;
    J.col(i) = (a - b) / (2 * h);
  }
  return J;
}

double check_all_segments(const Model& m, const Pose& pose, std::mt19937& rng) {
  Data d(m);
  forward_kinematics(m, d, pose);
  double worst = 0.0;
  MatX J(3, m.nv);
  for (std::size_t k = 0; k < m.size(); ++k) {
    for (int rep = 0; rep < 3; ++rep) {
      const Vec3 p_seg = point_on_solid(m.segments[k].solid, rng);
      const Vec3 p_world = d.world_from_segment[k] * p_seg;
      point_jacobian(m, d, static_cast<int>(k), p_world, J);
      const MatX Jn = numeric_jacobian(m, pose, static_cast<int>(k), p_seg);
      const double err = (J - Jn).cwiseAbs().maxCoeff();
      EXPECT_LT(err, 1e-7) << "segment " << m.segments[k].name;
      worst = std::max(worst, err);
      // Columns of joints that do not carry this segment are exactly zero.
      for (std::size_t j = 0; j < m.size(); ++j) {
        const auto& sup = m.support[k];
        if (std::find(sup.begin(), sup.end(), static_cast<int>(j)) != sup.end()) continue;
        EXPECT_EQ(J.middleCols(m.segments[j].idx_v, m.segments[j].nv).cwiseAbs().maxCoeff(), 0.0);
      }
    }
  }
  g_worst = std::max(g_worst, worst);
  std::printf("[jacobian] largest |J_analytic - J_numeric| so far: %.3g (m per unit qdot)\n", g_worst);
  return worst;
}

Camera test_camera() {
  Camera c;
  c.f = 800;
  c.cx = 320;
  c.cy = 240;
  // Looking along +Y_world at the human from 4 m in front (camera x right = +X, y down = -Z).
  Eigen::Matrix3d R;
  R << 1, 0, 0, 0, 0, -1, 0, 1, 0;
  c.cam_from_world.linear() = R;
  c.cam_from_world.translation() = -R * Vec3(0.2, -4.0, 1.0);
  return c;
}

}  // namespace

TEST(jacobian, every_segment_random_poses) {
  const Model m = standard_human(1.75);
  std::mt19937 rng(1);
  for (int trial = 0; trial < 10; ++trial) check_all_segments(m, random_pose(m, rng, 0.8), rng);
}

TEST(jacobian, every_segment_large_rotations) {
  const Model m = standard_human(1.6);
  std::mt19937 rng(2);
  for (int trial = 0; trial < 5; ++trial) check_all_segments(m, random_pose(m, rng, 2.5), rng);
}

TEST(jacobian, every_segment_near_limits) {
  const Model m = standard_human(1.9);
  std::mt19937 rng(3);
  for (int trial = 0; trial < 5; ++trial) check_all_segments(m, limit_pose(m, rng), rng);
}

TEST(jacobian, hinge_axis_not_x_and_ball_root_chain) {
  // A small hand-built chain with a hinge about an oblique axis and offset joint frames.
  Model m;
  Segment root;
  root.name = "root";
  root.parent_from_segment_rest.linear() = Eigen::AngleAxisd(0.3, Vec3(1, 2, 3).normalized()).toRotationMatrix();
  root.parent_from_segment_rest.translation() = Vec3(0.1, 0.2, 0.3);
  root.solid.length = 0.3;
  m.add_segment(root);
  Segment a;
  a.name = "a";
  a.parent = 0;
  a.joint = JointType::Hinge;
  a.hinge_axis = Vec3(0.3, -1.0, 0.5);
  a.parent_from_segment_rest.linear() = Eigen::AngleAxisd(-0.7, Vec3(0, 1, 1).normalized()).toRotationMatrix();
  a.parent_from_segment_rest.translation() = Vec3(0.0, 0.3, 0.05);
  a.solid.length = 0.4;
  m.add_segment(a);
  Segment b = a;
  b.name = "b";
  b.parent = 1;
  b.joint = JointType::Ball;
  m.add_segment(b);
  EXPECT_EQ(m.nv, 10);
  std::mt19937 rng(4);
  for (int trial = 0; trial < 10; ++trial) check_all_segments(m, random_pose(m, rng, 1.5), rng);
}

TEST(jacobian, many_points_match_single_points) {
  const Model m = standard_human();
  std::mt19937 rng(5);
  const Pose pose = random_pose(m, rng, 0.7);
  Data d(m);
  forward_kinematics(m, d, pose);
  const int n = 40;
  Eigen::VectorXi seg(n);
  Points3 pts(n, 3);
  for (int i = 0; i < n; ++i) {
    seg[i] = i % static_cast<int>(m.size());
    pts.row(i) = (d.world_from_segment[seg[i]] * point_on_solid(m.segments[seg[i]].solid, rng)).transpose();
  }
  MatX Jall(3 * n, m.nv), J(3, m.nv);
  points_jacobian(m, d, seg, pts, Jall);
  for (int i = 0; i < n; ++i) {
    point_jacobian(m, d, seg[i], pts.row(i).transpose(), J);
    EXPECT_LT((Jall.middleRows(3 * i, 3) - J).cwiseAbs().maxCoeff(), 1e-14);
  }
  MatX wrong(3 * n + 1, m.nv);
  EXPECT_THROW(points_jacobian(m, d, seg, pts, wrong), std::invalid_argument);
}

TEST(jacobian, gradient_rows_match_eq5_and_finite_differences) {
  // G^T J qdot must equal E_X dX + E_Y dY for the pixel motion (X, Y) of the point: compare
  // with projected finite differences, for the single-row and the many-row function.
  const Model m = standard_human();
  const Camera cam = test_camera();
  std::mt19937 rng(6);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Pose pose = random_pose(m, rng, 0.5);
  Data d(m);
  forward_kinematics(m, d, pose);
  const int n = static_cast<int>(m.size());
  Eigen::VectorXi seg(n);
  Points3 pts(n, 3);
  VecX ex(n), ey(n);
  std::vector<Vec3> p_seg(n);
  for (int i = 0; i < n; ++i) {
    seg[i] = i;
    p_seg[i] = point_on_solid(m.segments[i].solid, rng);
    pts.row(i) = (d.world_from_segment[i] * p_seg[i]).transpose();
    ex[i] = u(rng);
    ey[i] = u(rng);
  }
  MatX rows(n, m.nv);
  gradient_rows(cam, m, d, seg, pts, ex, ey, rows);
  MatX J(3, m.nv);
  double worst = 0.0;
  for (int i = 0; i < n; ++i) {
    point_jacobian(m, d, i, pts.row(i).transpose(), J);
    const Eigen::RowVectorXd row = gradient_row(cam, pts.row(i).transpose(), J, ex[i], ey[i]);
    EXPECT_LT((row - rows.row(i)).cwiseAbs().maxCoeff(), 1e-10 * (1 + row.cwiseAbs().maxCoeff()));
    const auto PJ = pixel_jacobian(cam, pts.row(i).transpose(), J);
    for (int c = 0; c < m.nv; ++c) {
      const double h = 1e-6;
      VecX e = VecX::Zero(m.nv);
      e[c] = h;
      Data da(m), db(m);
      forward_kinematics(m, da, integrate(m, pose, e));
      forward_kinematics(m, db, integrate(m, pose, -e));
      const Eigen::Vector2d dX =
          (cam.project(da.world_from_segment[i] * p_seg[i]) - cam.project(db.world_from_segment[i] * p_seg[i])) / (2 * h);
      const double expected = ex[i] * dX.x() + ey[i] * dX.y();
      // pixels per unit qdot can be ~1000: compare relative to that scale
      const double scale = 1.0 + dX.norm();
      EXPECT_NEAR(row[c], expected, 1e-6 * scale) << "point " << i << " column " << c;
      EXPECT_NEAR(PJ(0, c), dX.x(), 1e-6 * scale);
      EXPECT_NEAR(PJ(1, c), dX.y(), 1e-6 * scale);
      worst = std::max(worst, std::abs(row[c] - expected) / scale);
    }
  }
  std::printf("[jacobian] gradient rows: largest |analytic - numeric| / (1 + |dX/dq|) = %.3g\n", worst);
}

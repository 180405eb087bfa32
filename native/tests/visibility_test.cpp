// Projection against OpenCV, surface sampling density, z-buffer labels and occlusion.
#include <gtest/gtest.h>

#include <random>

#include "reenact/visibility.hpp"
#include "support/cameras.hpp"
// OpenCV's Eigen bridge needs Eigen first.
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

using namespace reenact;

namespace {

using reenact_test::look_at;

int count_segment(const std::vector<VisiblePoint>& v, int seg, bool include_silhouette) {
  int n = 0;
  for (const auto& p : v)
    if (p.segment == seg && (include_silhouette || !p.near_silhouette)) ++n;
  return n;
}

}  // namespace

TEST(visibility, projection_matches_opencv_projectPoints) {
  const Model m = standard_human(1.75);
  Data d(m);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  Pose pose = Pose::rest(m);
  for (std::size_t k = 1; k < m.size(); ++k) pose.rotations[k] = quat_exp(Vec3(u(rng), u(rng), u(rng)) * 0.3);
  forward_kinematics(m, d, pose);
  const Points3 P = landmark_positions(m, d);
  Camera cam = look_at(Vec3(1.2, -3.5, 1.4), Vec3(0, 0, 1.0), 912.5);
  cam.cx = 301.25;
  cam.cy = 250.75;
  Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor> px(P.rows(), 2);
  VecX depth(P.rows());
  project_points(cam, P, px, depth);
  std::vector<cv::Point3d> obj;
  for (Eigen::Index i = 0; i < P.rows(); ++i) obj.emplace_back(P(i, 0), P(i, 1), P(i, 2));
  cv::Mat R, rvec, tvec;
  const Eigen::Matrix3d Rm = cam.cam_from_world.linear();
  const Vec3 t = cam.cam_from_world.translation();
  cv::eigen2cv(Rm, R);
  cv::Rodrigues(R, rvec);
  tvec = (cv::Mat_<double>(3, 1) << t.x(), t.y(), t.z());
  const cv::Mat K = (cv::Mat_<double>(3, 3) << cam.f, 0, cam.cx, 0, cam.f, cam.cy, 0, 0, 1);
  std::vector<cv::Point2d> ref;
  cv::projectPoints(obj, rvec, tvec, K, cv::noArray(), ref);
  double worst = 0;
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    worst = std::max(worst, std::hypot(px(i, 0) - ref[i].x, px(i, 1) - ref[i].y));
    const Eigen::Vector2d single = cam.project(P.row(i).transpose());
    EXPECT_LT((single - px.row(i).transpose()).norm(), 1e-12);
  }
  EXPECT_LT(worst, 1e-6);
}

TEST(visibility, sampling_density_follows_points_per_pixel) {
  const Model m = standard_human(1.75);
  Data d(m);
  forward_kinematics(m, d, Pose::rest(m));
  const Camera cam = look_at(Vec3(0, -4.0, 1.0), Vec3(0, 0, 1.0));
  BodyRaster raster(m);
  raster.render(m, d, cam);
  int area = 0;
  for (auto l : raster.label()) area += l >= 0;
  ASSERT_GT(area, 5000);
  std::vector<SurfaceSample> samples;
  std::vector<VisiblePoint> vis;
  double previous = 0;
  for (double ppp : {0.05, 0.2, 0.8}) {
    sample_surface(m, d, cam, ppp, samples);
    visible_points(m, d, cam, samples, raster, VisibilityOptions(), vis);
    const double density = static_cast<double>(vis.size()) / area;
    // Front-facing surfaces are foreshortened, so the projected density is above ppp but the same
    // order; it must scale with ppp.
    EXPECT_GT(density, 0.7 * ppp) << ppp;
    EXPECT_LT(density, 3.0 * ppp) << ppp;
    EXPECT_GT(density, 2.5 * previous);
    previous = density;
    // Twice as far: a quarter of the projected area, about a quarter of the points.
  }
  const Camera far_cam = look_at(Vec3(0, -8.0, 1.0), Vec3(0, 0, 1.0));
  std::vector<SurfaceSample> near_s, far_s;
  sample_surface(m, d, cam, 0.5, near_s);
  sample_surface(m, d, far_cam, 0.5, far_s);
  const double ratio = static_cast<double>(far_s.size()) / near_s.size();
  EXPECT_GT(ratio, 0.18);
  EXPECT_LT(ratio, 0.35);
}

TEST(visibility, samples_lie_on_solid_surfaces_with_outward_normals) {
  Model m;
  Segment s;
  s.name = "cyl";
  s.solid.type = SolidType::TaperedCylinder;
  s.solid.length = 0.5;
  s.solid.radii_base = {0.1, 0.06};
  s.solid.radii_tip = {0.05, 0.04};
  m.add_segment(s);
  for (SolidType t : {SolidType::TaperedCylinder, SolidType::Ellipsoid, SolidType::Capsule}) {
    s.solid.type = t;
    std::vector<SurfaceSample> out;
    sample_solid(s.solid, 0, 0.01, out);
    ASSERT_GT(out.size(), 100u);
    for (const auto& p : out) {
      const Vec3& q = p.p_segment;
      double implicit = 0;
      Vec3 grad;
      if (t == SolidType::TaperedCylinder) {
        const double u = q.y() / s.solid.length;
        const Eigen::Vector2d r = (1 - u) * s.solid.radii_base + u * s.solid.radii_tip;
        implicit = std::hypot(q.x() / r.x(), q.z() / r.y()) - 1;
        grad = Vec3(q.x(), 0, q.z());
      } else if (t == SolidType::Ellipsoid) {
        const double c = 0.5 * s.solid.length;
        implicit = std::sqrt(std::pow(q.x() / 0.1, 2) + std::pow((q.y() - c) / c, 2) + std::pow(q.z() / 0.06, 2)) - 1;
        grad = Vec3(q.x() / 0.01, (q.y() - c) / (c * c), q.z() / 0.0036);
      } else {
        const double y = std::clamp(q.y(), 0.1, 0.4);
        implicit = (q - Vec3(0, y, 0)).norm() / 0.1 - 1;
        grad = q - Vec3(0, y, 0);
      }
      EXPECT_NEAR(implicit, 0.0, 1e-9);
      EXPECT_GT(p.n_segment.dot(grad), 0.0);  // outward
      EXPECT_NEAR(p.n_segment.norm(), 1.0, 1e-12);
    }
  }
}

TEST(visibility, raster_depth_matches_exact_solid) {
  // A capsule and an ellipsoid seen along their radius: the centre pixel's depth is the
  // distance to the axis minus the radius (up to the tessellation's chord error).
  for (SolidType t : {SolidType::Capsule, SolidType::Ellipsoid, SolidType::TaperedCylinder}) {
    Model m;
    Segment s;
    s.name = "s";
    s.solid.type = t;
    s.solid.length = 0.6;
    s.solid.radii_base = s.solid.radii_tip = {0.1, 0.1};
    s.parent_from_segment_rest.linear() = Eigen::AngleAxisd(M_PI / 2, Vec3::UnitX()).toRotationMatrix();
    m.add_segment(s);  // +Y along world Z at the origin
    Data d(m);
    forward_kinematics(m, d, Pose::rest(m));
    const Camera cam = look_at(Vec3(0, -3.0, 0.3), Vec3(0, 0, 0.3));
    BodyRaster raster(m, 48);
    raster.render(m, d, cam);
    const int cx = static_cast<int>(std::lround(cam.cx)), cy = static_cast<int>(std::lround(cam.cy));
    EXPECT_EQ(raster.label_at(cx, cy), 0);
    EXPECT_NEAR(raster.depth_at(cx, cy), 2.9, 0.1 * (1 - std::cos(M_PI / 48)) + 1e-4);
    EXPECT_EQ(raster.label_at(2, 2), -1);
    int seg;
    Vec3 p;
    double depth;
    ASSERT_TRUE(raster.surface_at(d, cam, cx, cy, seg, p, depth));
    EXPECT_NEAR(p.y(), 0.3, 2e-3);
    EXPECT_NEAR(std::hypot(p.x(), p.z()), 0.1, 1e-3);
  }
}

TEST(visibility, limb_hides_limb_from_the_side) {
  // Seen from the actor's left (+X), the left leg stands in front of the right leg: no inner
  // point of the right thigh or shin may be reported visible.
  const Model m = standard_human(1.75);
  Data d(m);
  forward_kinematics(m, d, Pose::rest(m));
  const Camera cam = look_at(Vec3(6.0, 0.0, 0.6), Vec3(0, 0, 0.6), 1000);
  BodyRaster raster(m);
  raster.render(m, d, cam);
  std::vector<SurfaceSample> samples;
  sample_surface(m, d, cam, 0.5, samples);
  std::vector<VisiblePoint> vis;
  visible_points(m, d, cam, samples, raster, VisibilityOptions(), vis);
  const int lt = m.segment_index("thigh.L"), rt = m.segment_index("thigh.R");
  const int ls = m.segment_index("shin.L"), rs = m.segment_index("shin.R");
  EXPECT_GT(count_segment(vis, lt, false), 100);
  EXPECT_GT(count_segment(vis, ls, false), 100);
  EXPECT_EQ(count_segment(vis, rt, false), 0);
  EXPECT_EQ(count_segment(vis, rs, false), 0);
  // Without the z-buffer the right leg's front-facing half would be there.
  int facing = 0;
  for (const auto& s : samples) {
    if (s.segment != rt) continue;
    const Vec3 n = d.world_from_segment[rt].linear() * s.n_segment;
    facing += n.x() > 0.2;
  }
  EXPECT_GT(facing, 50);
  // The label image shows the left thigh where the right one would be.
  const Vec3 right_knee_front = d.world_from_segment[rt] * Vec3(0, 0.3, 0);
  const Eigen::Vector2d px = cam.project(right_knee_front);
  EXPECT_EQ(raster.label_at(static_cast<int>(std::lround(px.x())), static_cast<int>(std::lround(px.y()))), lt);
}

TEST(visibility, forearm_in_front_of_chest_occludes_it) {
  // The left upper arm raised forward and the elbow bent across the chest: from the front, chest
  // points behind the forearm are dropped, those beside it are kept; back points never appear.
  const Model m = standard_human(1.75);
  Data d(m);
  Pose pose = Pose::rest(m);
  const int ua = m.segment_index("upper_arm.L"), fa = m.segment_index("forearm.L"), chest = m.segment_index("chest");
  // Shoulder: bring the arm horizontal and forward (rotate about the segment X, flexion).
  pose.rotations[ua] = quat_exp(Vec3(1.3, 0, 0));
  pose.rotations[fa] = quat_exp(Vec3(1.6, 0, 0));
  forward_kinematics(m, d, pose);
  const Camera cam = look_at(Vec3(0, -4.0, 1.25), Vec3(0, 0, 1.25), 1000);
  BodyRaster raster(m);
  raster.render(m, d, cam);
  std::vector<SurfaceSample> samples;
  sample_surface(m, d, cam, 1.0, samples);
  std::vector<VisiblePoint> vis;
  visible_points(m, d, cam, samples, raster, VisibilityOptions(), vis);
  int forearm_pixels = 0;
  for (auto l : raster.label()) forearm_pixels += l == fa;
  ASSERT_GT(forearm_pixels, 200) << "the forearm should be in view";
  int hidden_chest = 0, shown_chest = 0;
  for (const auto& s : samples) {
    if (s.segment != chest) continue;
    const Vec3 p = d.world_from_segment[chest] * s.p_segment;
    const Vec3 n = d.world_from_segment[chest].linear() * s.n_segment;
    if (n.dot(p - cam.center_world()) >= 0) continue;  // back of the chest
    const Eigen::Vector2d px = cam.project(p);
    const int lab = raster.label_at(static_cast<int>(std::lround(px.x())), static_cast<int>(std::lround(px.y())));
    bool reported = false;
    for (const auto& v : vis)
      if (v.segment == chest && (v.p_segment - s.p_segment).norm() < 1e-12) reported = true;
    if (lab == fa || lab == m.segment_index("hand.L")) {
      ++hidden_chest;
      EXPECT_FALSE(reported);
    } else if (lab == chest) {
      ++shown_chest;
      EXPECT_TRUE(reported);
    }
  }
  EXPECT_GT(hidden_chest, 20);
  EXPECT_GT(shown_chest, 50);
  for (const auto& v : vis) {
    const int lab = raster.label_at(static_cast<int>(std::lround(v.pixel.x())), static_cast<int>(std::lround(v.pixel.y())));
    // An inner visible point shows its own segment, or one it joins (the solids meet at joints).
    if (!v.near_silhouette && lab != v.segment)
      EXPECT_TRUE(m.segments[v.segment].parent == lab || m.segments[lab].parent == v.segment ||
                  m.segments[v.segment].parent == m.segments[lab].parent)
          << m.segments[v.segment].name << " under " << m.segments[lab].name;
  }
}

TEST(visibility, silhouette_marks_the_outline) {
  const Model m = standard_human(1.75);
  Data d(m);
  forward_kinematics(m, d, Pose::rest(m));
  const Camera cam = look_at(Vec3(0, -4.0, 1.0), Vec3(0, 0, 1.0), 800);
  BodyRaster raster(m);
  raster.render(m, d, cam);
  std::vector<SurfaceSample> samples;
  sample_surface(m, d, cam, 1.0, samples);
  std::vector<VisiblePoint> vis;
  VisibilityOptions opt;
  visible_points(m, d, cam, samples, raster, opt, vis);
  int marked = 0;
  for (const auto& v : vis) {
    const int x = static_cast<int>(std::lround(v.pixel.x())), y = static_cast<int>(std::lround(v.pixel.y()));
    bool near_background = false;
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) near_background |= raster.label_at(x + dx, y + dy) < 0;
    if (near_background) EXPECT_TRUE(v.near_silhouette);
    marked += v.near_silhouette;
  }
  EXPECT_GT(marked, 50);
  EXPECT_LT(marked, static_cast<int>(vis.size()) / 2);
  opt.drop_silhouette = true;
  std::vector<VisiblePoint> kept;
  visible_points(m, d, cam, samples, raster, opt, kept);
  EXPECT_EQ(kept.size() + marked, vis.size());
  // Re-rendering the same raster at a new pose clears the old pixels.
  Pose moved = Pose::rest(m);
  moved.root_translation += Vec3(0.5, 0, 0);
  forward_kinematics(m, d, moved);
  const int x_old = static_cast<int>(std::lround(cam.project(Vec3(-0.3, 0, 1.0)).x()));
  raster.render(m, d, cam);
  EXPECT_EQ(raster.label_at(x_old, static_cast<int>(std::lround(cam.cy))), -1);
}

TEST(visibility, samples_stay_put_for_small_depth_changes) {
  const Model m = standard_human(1.75);
  Data d(m);
  forward_kinematics(m, d, Pose::rest(m));
  std::vector<SurfaceSample> a, b;
  sample_surface(m, d, look_at(Vec3(0, -4.0, 1.0), Vec3(0, 0, 1.0)), 0.5, a);
  sample_surface(m, d, look_at(Vec3(0, -4.05, 1.0), Vec3(0, 0, 1.0)), 0.5, b);
  // Per segment: identical sample sets unless its spacing crossed a quantisation step.
  int identical = 0;
  for (std::size_t k = 0; k < m.size(); ++k) {
    std::vector<Vec3> pa, pb;
    for (const auto& s : a)
      if (s.segment == static_cast<int>(k)) pa.push_back(s.p_segment);
    for (const auto& s : b)
      if (s.segment == static_cast<int>(k)) pb.push_back(s.p_segment);
    bool same = pa.size() == pb.size();
    for (std::size_t i = 0; same && i < pa.size(); ++i) same = (pa[i] - pb[i]).norm() < 1e-12;
    identical += same;
  }
  EXPECT_GE(identical, static_cast<int>(0.8 * m.size()));
}

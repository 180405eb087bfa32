// Cost of the robot model per tracker iteration: forward kinematics, surface sampling, the
// z-buffer, visibility, Jacobians / gradient rows — at one pose, one core.
// Usage: bench_model [--reps N]   (run by `./reenact bench model`)
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "reenact/body.hpp"
#include "reenact/camera.hpp"
#include "reenact/collision.hpp"
#include "reenact/visibility.hpp"

using namespace reenact;

namespace {

int g_reps = 200;

// Median wall time of fn() in microseconds.
double time_us(const std::function<void()>& fn) {
  std::vector<double> t;
  fn();  // warm up
  for (int r = 0; r < g_reps; ++r) {
    const auto a = std::chrono::steady_clock::now();
    fn();
    const auto b = std::chrono::steady_clock::now();
    t.push_back(std::chrono::duration<double, std::micro>(b - a).count());
  }
  std::nth_element(t.begin(), t.begin() + t.size() / 2, t.end());
  return t[t.size() / 2];
}

Camera front_camera(double distance, double f = 600) {
  Camera c;
  c.f = f;
  c.cx = 319.5;
  c.cy = 239.5;
  c.width = 640;
  c.height = 480;
  Eigen::Matrix3d R;
  R << 1, 0, 0, 0, 0, -1, 0, 1, 0;  // looking along +Y_world, image y down = -Z_world
  c.cam_from_world.linear() = R;
  c.cam_from_world.translation() = -R * Vec3(0.3, -distance, 1.0);
  return c;
}

Pose walking_pose(const Model& m) {
  Pose p = Pose::rest(m);
  auto set = [&](const char* name, const Vec3& w) { p.rotations[m.segment_index(name)] = quat_exp(w); };
  set("thigh.L", Vec3(-0.5, 0, 0));
  set("shin.L", Vec3(0.4, 0, 0));
  set("thigh.R", Vec3(0.3, 0, 0));
  set("upper_arm.L", Vec3(0.4, 0, 0.1));
  set("forearm.L", Vec3(0.6, 0, 0));
  set("upper_arm.R", Vec3(-0.3, 0, 0));
  set("abdomen", Vec3(0.05, 0.2, 0));
  p.rotations[0] = quat_exp(Vec3(0, 0.3, 0));  // turned a little towards the camera
  return p;
}

// A chain of `n` ball-jointed capsules (the worst case: every point depends on every joint
// before it), coiled in front of the camera.
Model chain_model(int n) {
  Model m;
  const double len = 1.6 / n;
  for (int i = 0; i < n; ++i) {
    Segment s;
    s.name = "s" + std::to_string(i);
    s.parent = i - 1;
    s.joint = i == 0 ? JointType::Root : JointType::Ball;
    if (i == 0) {
      s.parent_from_segment_rest.translation() = Vec3(0, 0, 0.2);
      s.parent_from_segment_rest.linear() = Eigen::AngleAxisd(M_PI / 2, Vec3::UnitX()).toRotationMatrix();  // +Y up
    } else {
      s.parent_from_segment_rest.translation() = Vec3(0, len, 0);
      s.parent_from_segment_rest.linear() = Eigen::AngleAxisd(0.15, Vec3::UnitZ()).toRotationMatrix();
    }
    s.solid.type = SolidType::Capsule;
    s.solid.length = len;
    s.solid.radii_base = s.solid.radii_tip = {0.12, 0.12};
    m.add_segment(s);
  }
  return m;
}

struct Frame {
  const Model& model;
  Camera camera;
  Pose pose;
  Data data;
  BodyRaster raster;
  std::vector<SurfaceSample> samples;
  std::vector<VisiblePoint> visible;
  VisibilityOptions options;
  Eigen::VectorXi segs;
  Points3 pts;
  VecX ex, ey;
  MatX rows, J;

  Frame(const Model& m, const Camera& c, const Pose& p) : model(m), camera(c), pose(p), data(m), raster(m) {}

  void fk() { forward_kinematics(model, data, pose); }
  void sample(double ppp) { sample_surface(model, data, camera, ppp, samples); }
  void render() { raster.render(model, data, camera); }
  void visibility() { visible_points(model, data, camera, samples, raster, options, visible); }
  void pack() {  // what a tracker does with the visible points before building rows
    const Eigen::Index n = static_cast<Eigen::Index>(visible.size());
    segs.resize(n);
    pts.resize(n, 3);
    ex.setConstant(n, 0.3);
    ey.setConstant(n, -0.2);
    for (Eigen::Index i = 0; i < n; ++i) {
      segs[i] = visible[i].segment;
      pts.row(i) = visible[i].p_world.transpose();
    }
    rows.resize(n, model.nv);
    J.resize(3 * n, model.nv);
  }
  void gradient() { gradient_rows(camera, model, data, segs, pts, ex, ey, rows); }
  void jacobians() { points_jacobian(model, data, segs, pts, J); }
};

// points_per_pixel giving about `target` visible points.
double ppp_for(Frame& fr, int target) {
  double lo = 1e-3, hi = 20.0;
  fr.fk();
  fr.render();
  for (int it = 0; it < 30; ++it) {
    const double mid = std::sqrt(lo * hi);
    fr.sample(mid);
    fr.visibility();
    if (static_cast<int>(fr.visible.size()) < target) lo = mid; else hi = mid;
  }
  return hi;
}

void row(Frame& fr, int target, const char* label) {
  const double ppp = ppp_for(fr, target);
  fr.fk();
  fr.sample(ppp);
  fr.render();
  fr.visibility();
  fr.pack();
  const double t_fk = time_us([&] { fr.fk(); });
  const double t_sample = time_us([&] { fr.sample(ppp); });
  const double t_render = time_us([&] { fr.render(); });
  const double t_vis = time_us([&] { fr.visibility(); });
  const double t_rows = time_us([&] { fr.gradient(); });
  const double t_jac = time_us([&] { fr.jacobians(); });
  int body_pixels = 0;
  for (auto l : fr.raster.label()) body_pixels += l >= 0;
  const double total = t_fk + t_sample + t_render + t_vis + t_rows;
  std::printf("%-22s %4zu %3d %7zu %6zu %6d %7.1f %7.1f %7.1f %7.1f %7.1f %8.1f  %8.1f\n", label, fr.model.size(),
              fr.model.nv, fr.samples.size(), fr.visible.size(), body_pixels, t_fk, t_sample, t_render, t_vis, t_rows,
              t_jac, total);
}

void header() {
  std::printf("%-22s %4s %3s %7s %6s %6s %7s %7s %7s %7s %7s %8s  %8s\n", "case", "segs", "nv", "samples", "visible",
              "pixels", "fk_us", "samp_us", "zbuf_us", "vis_us", "GtJ_us", "J3N_us", "total_us");
}

}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--reps") && i + 1 < argc) g_reps = std::max(5, std::atoi(argv[++i]));
    else {
      std::fprintf(stderr, "usage: bench_model [--reps N]\n");
      return 2;
    }
  }
  std::printf("reenact model benchmark: one core, 640x480, median of %d runs, microseconds.\n", g_reps);
  std::printf("total = FK + surface sampling + z-buffer + visibility + gradient rows G^T J (all the tracker needs\n"
              "per pose); J3N = full 3N x nv point Jacobians, for comparison (not in total).\n\n");
  const Model human = standard_human(1.75);
  const Pose pose = walking_pose(human);

  std::printf("Growth with points (standard human, 17 segments, 4 m from the camera):\n");
  header();
  for (int n : {500, 1000, 2000, 4000, 8000}) {
    Frame fr(human, front_camera(4.0), pose);
    row(fr, n, ("human " + std::to_string(n) + " pts").c_str());
  }
  std::printf("\nGrowth with image size of the body (2,000 points):\n");
  header();
  for (double dist : {8.0, 4.0, 2.5}) {
    Frame fr(human, front_camera(dist), pose);
    char label[64];
    std::snprintf(label, sizeof label, "human at %.1f m", dist);
    row(fr, 2000, label);
  }
  std::printf("\nGrowth with segments (a chain: every point depends on every joint above it; 2,000 points):\n");
  header();
  for (int s : {4, 8, 17, 34, 68}) {
    const Model chain = chain_model(s);
    Frame fr(chain, front_camera(4.0), Pose::rest(chain));
    row(fr, 2000, ("chain " + std::to_string(s) + " segs").c_str());
  }

  // Interference check cost: all segment pairs between two actors.
  const Model other = standard_human(1.6);
  Pose pose_b = Pose::rest(other);
  pose_b.root_translation += Vec3(0.5, 0.0, 0.0);
  Data da(human), db(other);
  forward_kinematics(human, da, pose);
  forward_kinematics(other, db, pose_b);
  MatX dist;
  const double t_pairs = time_us([&] { body_distances(human, da, other, db, dist); });
  std::printf("\nbody_distances (17 x 17 solid pairs, two actors): %.1f us\n", t_pairs);
  return 0;
}

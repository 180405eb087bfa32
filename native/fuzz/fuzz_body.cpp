// libFuzzer target: the robot model's evaluation on untrusted numbers. Pose arrays, cameras and
// solids reach the core from files (shot/alignment JSON, .blend custom properties) and from
// Python; whatever they hold, the core must answer or throw std::invalid_argument /
// std::runtime_error, never read or write out of bounds, hang, or abort.
//
// Build and run (clang, ASan + UBSan; not part of the normal build):
//   CXX=clang++ cmake -S . -B build-fuzz -DREENACT_BUILD_FUZZ=ON -DREENACT_BUILD_PYTHON=OFF \
//       -DREENACT_BUILD_TESTS=OFF -DREENACT_BUILD_BENCH=OFF -DCMAKE_BUILD_TYPE=RelWithDebInfo
//   cmake --build build-fuzz --target fuzz_body
//   build-fuzz/fuzz_body -max_total_time=60 -rss_limit_mb=1024
#include <cmath>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <vector>

#include "reenact/body.hpp"
#include "reenact/kinematics.hpp"
#include "reenact/camera.hpp"
#include "reenact/collision.hpp"
#include "reenact/visibility.hpp"

#include "fuzz_input.hpp"

using namespace reenact;

namespace {

using reenact_fuzz::Input;

Model g_model = standard_human();

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Input in{data, size};
  Model model = g_model;
  // A few solids replaced by arbitrary ones (set_solid in Python checks less than this does).
  for (int k = in.small(0, 3); k > 0; --k) {
    Solid& s = model.segments[in.small(0, static_cast<int>(model.size()) - 1)].solid;
    s.type = static_cast<SolidType>(in.small(0, 2));
    s.length = in.num(0.0, 2.0);
    s.radii_base = Eigen::Vector2d(in.num(0.0, 0.5), in.num(0.0, 0.5));
    s.radii_tip = Eigen::Vector2d(in.num(0.0, 0.5), in.num(0.0, 0.5));
  }

  Pose pose = Pose::rest(model);
  pose.root_translation = Vec3(in.num(-3, 3), in.num(-3, 3), in.num(-1, 3));
  for (auto& q : pose.rotations) {
    if (in.byte() < 128) continue;
    Quat r(in.num(-1, 1), in.num(-1, 1), in.num(-1, 1), in.num(-1, 1));
    if (r.norm() > 1e-9 && std::isfinite(r.norm())) q = r.normalized();
  }

  Camera cam;
  cam.f = in.num(10, 2000);
  cam.width = in.small(1, 200);
  cam.height = in.small(1, 200);
  cam.cx = in.num(-50, 250);
  cam.cy = in.num(-50, 250);
  Eigen::AngleAxisd turn(in.num(-3.2, 3.2), Vec3(in.num(-1, 1), in.num(-1, 1), in.num(-1, 1)).normalized());
  Isometry3 cfw = Isometry3::Identity();
  cfw.linear() = (Eigen::AngleAxisd(-M_PI / 2, Vec3::UnitX()) * turn).toRotationMatrix();
  cfw.translation() = Vec3(in.num(-2, 2), in.num(-2, 2), in.num(1, 8));
  cam.cam_from_world = cfw;

  // Pose and solids as Python would hand them over: finite, or rejected at the boundary.
  bool finite = pose.root_translation.allFinite();
  for (const auto& q : pose.rotations) finite = finite && q.coeffs().allFinite();
  for (const auto& s : model.segments)
    finite = finite && std::isfinite(s.solid.length) && s.solid.radii_base.allFinite() && s.solid.radii_tip.allFinite() &&
             s.solid.length >= 0 && (s.solid.radii_base.array() >= 0).all() && (s.solid.radii_tip.array() >= 0).all();
  try {
    cam.validate();
  } catch (const std::invalid_argument&) {
    return 0;
  }
  if (!finite) return 0;

  try {
    Data d(model);
    forward_kinematics(model, d, pose);
    landmark_positions(model, d);
    std::vector<SurfaceSample> samples;
    sample_surface(model, d, cam, in.num(1e-3, 0.3), samples);  // the tracker uses 0.05
    BodyRaster raster(model, in.small(3, 24));
    raster.render(model, d, cam);
    for (int y = raster.y0; y < raster.y1; y += 7)
      for (int x = raster.x0; x < raster.x1; x += 7) {
        int seg;
        Vec3 ps;
        double z;
        raster.surface_at(d, cam, x, y, seg, ps, z);
      }
    VisibilityOptions o;
    o.silhouette_margin = in.small(0, 8);
    o.drop_silhouette = in.byte() & 1;
    std::vector<VisiblePoint> vis;
    visible_points(model, d, cam, samples, raster, o, vis);
    if (!vis.empty()) {
      const std::size_t m = std::min<std::size_t>(vis.size(), 64);
      Eigen::VectorXi segs(m);
      Points3 P(m, 3);
      VecX ex(m), ey(m);
      for (std::size_t i = 0; i < m; ++i) {
        segs[i] = vis[i].segment;
        P.row(i) = vis[i].p_world.transpose();
        ex[i] = in.num(-1, 1);
        ey[i] = in.num(-1, 1);
      }
      MatX rows(m, model.nv);
      gradient_rows(cam, model, d, segs, P, ex, ey, rows);
    }
    MatX dist;
    body_distances(model, d, g_model, d, dist);
    VecX qdot(model.nv);
    for (int i = 0; i < model.nv; ++i) qdot[i] = in.num(-2, 2);
    if (qdot.allFinite()) {
      Pose next = integrate(model, pose, qdot, 1.0);
      difference(model, pose, next);
      clamp_to_limits(model, next);
    }
  } catch (const std::invalid_argument&) {
  } catch (const std::runtime_error&) {
  }
  return 0;
}

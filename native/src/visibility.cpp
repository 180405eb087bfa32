// Surface sampling, z-buffer rasterisation of the solids, visible sample points.
#include "reenact/visibility.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace reenact {

namespace {

constexpr double kNear = 1e-3;  // metres: triangles closer than this to the camera are skipped
constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr double kMaxSamplesPerSolid = 200000.0;  // ~11 MB of samples per segment at most

double ellipse_perimeter(double a, double b) {  // Ramanujan's first approximation
  return M_PI * (3.0 * (a + b) - std::sqrt((3.0 * a + b) * (a + 3.0 * b)));
}

int count_for(double length, double spacing, int minimum) {
  return std::max(minimum, static_cast<int>(std::lround(length / spacing)));
}

// Capsule's radius and axis range, clamped so a short capsule is a sphere.
void capsule_axis(const Solid& s, double& r, double& y0, double& y1) {
  r = std::min(s.radii_base.x(), 0.5 * s.length);
  y0 = r;
  y1 = s.length - r;
}

void ring_points(int segment, double a, double b, double y, double ny, int n, double phase,
                 std::vector<SurfaceSample>& out, double na, double nb) {
  // Points (a cos, y, b sin) with normals from (na cos, ny, nb sin) normalised.
  const double step = 2.0 * M_PI / n, cs = std::cos(step), ss = std::sin(step);
  double c = std::cos(phase * step), s = std::sin(phase * step);
  for (int j = 0; j < n; ++j) {
    if (j > 0) {
      const double c2 = c * cs - s * ss;
      s = s * cs + c * ss;
      c = c2;
    }
    SurfaceSample p;
    p.segment = segment;
    p.p_segment = Vec3(a * c, y, b * s);
    p.n_segment = Vec3(na * c, ny, nb * s).normalized();
    out.push_back(p);
  }
}

}  // namespace

void sample_solid(const Solid& solid, int segment, double spacing, std::vector<SurfaceSample>& out) {
  if (!(spacing > 0.0)) throw std::invalid_argument("sample_solid: spacing must be > 0");
  const double L = solid.length;
  if (!(L > 0.0)) return;
  // Bound the samples per solid: a body against the lens, a huge points_per_pixel or a huge
  // solid must cost a bounded amount of memory and time, never hang the caller.
  const double r_max = std::max({solid.radii_base.x(), solid.radii_base.y(), solid.radii_tip.x(),
                                 solid.radii_tip.y(), 1e-6});
  const double area_bound = 2.0 * M_PI * r_max * (L + 2.0 * r_max);  // >= every solid type's area
  if (!std::isfinite(area_bound)) throw std::invalid_argument("sample_solid: solid size is not finite");
  spacing = std::max(spacing, std::sqrt(area_bound / kMaxSamplesPerSolid));
  switch (solid.type) {
    case SolidType::TaperedCylinder: {
      const double a0 = std::max(solid.radii_base.x(), 1e-6), b0 = std::max(solid.radii_base.y(), 1e-6);
      const double a1 = std::max(solid.radii_tip.x(), 1e-6), b1 = std::max(solid.radii_tip.y(), 1e-6);
      const double da = (a1 - a0) / L, db = (b1 - b0) / L;
      const int rings = count_for(L, spacing, 1);
      for (int i = 0; i < rings; ++i) {
        const double t = (i + 0.5) / rings;
        const double a = a0 + t * (a1 - a0), b = b0 + t * (b1 - b0);
        const int n = count_for(ellipse_perimeter(a, b), spacing, 4);
        // Normal of (x/a(y))^2 + (z/b(y))^2 = 1 at (a cos, y, b sin): (cos/a, -(cos^2 a'/a + sin^2 b'/b), sin/b);
        // the y part depends on phi, so compute per point.
        const double phase = (i % 2) ? 0.5 : 0.0;
        const double step = 2.0 * M_PI / n, cs = std::cos(step), ss = std::sin(step);
        double c = std::cos(phase * step), s = std::sin(phase * step);
        for (int j = 0; j < n; ++j) {
          if (j > 0) {  // rotate (c, s) by one step instead of calling cos/sin per point
            const double c2 = c * cs - s * ss;
            s = s * cs + c * ss;
            c = c2;
          }
          SurfaceSample p;
          p.segment = segment;
          p.p_segment = Vec3(a * c, t * L, b * s);
          p.n_segment = Vec3(c / a, -(c * c * da / a + s * s * db / b), s / b).normalized();
          out.push_back(p);
        }
      }
      break;
    }
    case SolidType::Ellipsoid: {
      const double a = std::max(solid.radii_base.x(), 1e-6), b = std::max(solid.radii_base.y(), 1e-6);
      const double c = 0.5 * L;
      const int rings = count_for(M_PI * 0.5 * (0.5 * (a + b) + c), spacing, 2);
      for (int i = 0; i < rings; ++i) {
        const double th = (i + 0.5) * M_PI / rings;
        const double st = std::sin(th), ct = std::cos(th);
        const int n = count_for(ellipse_perimeter(a * st, b * st), spacing, 3);
        // point (a st cos, c - c ct, b st sin); normal (st cos / a, -ct / c, st sin / b)
        ring_points(segment, a * st, b * st, c - c * ct, -ct / c, n, (i % 2) ? 0.5 : 0.0, out, st / a, st / b);
      }
      break;
    }
    case SolidType::Capsule: {
      double r, y0, y1;
      capsule_axis(solid, r, y0, y1);
      if (!(r > 0.0)) return;
      const int n = count_for(2.0 * M_PI * r, spacing, 4);
      const int rings = y1 > y0 ? static_cast<int>(std::lround((y1 - y0) / spacing)) : 0;
      for (int i = 0; i < rings; ++i)
        ring_points(segment, r, r, y0 + (i + 0.5) * (y1 - y0) / rings, 0.0, n, (i % 2) ? 0.5 : 0.0, out, 1.0, 1.0);
      const int cap_rings = count_for(0.5 * M_PI * r, spacing, 1);
      for (int i = 0; i < cap_rings; ++i) {
        const double th = (i + 0.5) * 0.5 * M_PI / cap_rings;  // from the pole
        const double st = std::sin(th), ct = std::cos(th);
        const int m = count_for(2.0 * M_PI * r * st, spacing, 3);
        ring_points(segment, r * st, r * st, y0 - r * ct, -ct, m, 0.0, out, st, st);
        ring_points(segment, r * st, r * st, y1 + r * ct, ct, m, 0.5, out, st, st);
      }
      break;
    }
  }
}

void sample_surface(const Model& model, const Data& data, const Camera& camera, double points_per_pixel,
                    std::vector<SurfaceSample>& out, int min_segment_points) {
  if (!(points_per_pixel > 0.0)) throw std::invalid_argument("sample_surface: points_per_pixel must be > 0");
  out.clear();
  const double root_density = std::sqrt(points_per_pixel);
  const double floor_points = std::min(double(std::max(min_segment_points, 0)), kMaxSamplesPerSolid / 4);
  for (std::size_t k = 0; k < model.size(); ++k) {
    const Solid& s = model.segments[k].solid;
    const Vec3 centre = camera.cam_from_world * (data.world_from_segment[k] * Vec3(0, 0.5 * s.length, 0));
    if (centre.z() <= kNear) continue;  // behind the camera: nothing to see
    // One pixel spans z / f metres at depth z; never finer than 0.1 mm.
    // Quantised to steps of 2^(1/4) (density within +-9% of the request) so that the same
    // points come back from frame to frame while the segment's depth changes a little.
    double exact = std::max(centre.z() / (camera.f * root_density), 1e-4);
    if (floor_points > 0) {
      // about half the surface faces the camera: spacing^2 = (area / 2) / floor at most
      const double rb = 0.5 * (s.radii_base.x() + s.radii_base.y()), rt = 0.5 * (s.radii_tip.x() + s.radii_tip.y());
      const double r = rt > 0 ? 0.5 * (rb + rt) : rb;
      const double area = 2.0 * M_PI * r * (s.length + r);
      if (area > 0 && std::isfinite(area)) exact = std::max(std::min(exact, std::sqrt(0.5 * area / floor_points)), 1e-4);
    }
    const double spacing = std::exp2(std::round(4.0 * std::log2(exact)) / 4.0);
    sample_solid(s, static_cast<int>(k), spacing, out);
  }
}

// ---------------------------------------------------------------------------------------------
// BodyRaster

BodyRaster::BodyRaster(const Model& model, int sides) {
  sides = std::max(sides, 6);
  meshes_.resize(model.size());
  for (std::size_t k = 0; k < model.size(); ++k) {
    const Solid& s = model.segments[k].solid;
    Mesh& m = meshes_[k];
    const double L = s.length;
    double lo = 0.01 * L, hi = 0.99 * L;  // axis range used to orient faces outward
    auto add_ring = [&](double a, double b, double y) {
      for (int j = 0; j < sides; ++j) {
        const double phi = j * 2.0 * M_PI / sides;
        m.vertices.emplace_back(a * std::cos(phi), y, b * std::sin(phi));
      }
    };
    auto stitch = [&](int r0, int r1) {  // quads between two rings starting at vertex r0, r1
      for (int j = 0; j < sides; ++j) {
        const int j1 = (j + 1) % sides;
        m.faces.emplace_back(r0 + j, r0 + j1, r1 + j1);
        m.faces.emplace_back(r0 + j, r1 + j1, r1 + j);
      }
    };
    auto fan = [&](int centre, int ring) {
      for (int j = 0; j < sides; ++j) m.faces.emplace_back(centre, ring + j, ring + (j + 1) % sides);
    };
    if (!(L > 0.0)) continue;
    switch (s.type) {
      case SolidType::TaperedCylinder: {
        add_ring(s.radii_base.x(), s.radii_base.y(), 0.0);
        add_ring(s.radii_tip.x(), s.radii_tip.y(), L);
        stitch(0, sides);
        m.vertices.emplace_back(0, 0, 0);
        m.vertices.emplace_back(0, L, 0);
        fan(2 * sides, 0);
        fan(2 * sides + 1, sides);
        break;
      }
      case SolidType::Ellipsoid: {
        const double a = s.radii_base.x(), b = s.radii_base.y(), c = 0.5 * L;
        const int lat = std::max(6, sides / 2);
        for (int i = 1; i < lat; ++i) {
          const double th = i * M_PI / lat;
          add_ring(a * std::sin(th), b * std::sin(th), c - c * std::cos(th));
        }
        for (int i = 0; i + 1 < lat - 1; ++i) stitch(i * sides, (i + 1) * sides);
        const int pole0 = static_cast<int>(m.vertices.size());
        m.vertices.emplace_back(0, 0, 0);
        m.vertices.emplace_back(0, L, 0);
        fan(pole0, 0);
        fan(pole0 + 1, (lat - 2) * sides);
        lo = hi = c;
        break;
      }
      case SolidType::Capsule: {
        double r, y0, y1;
        capsule_axis(s, r, y0, y1);
        const int lat = std::max(3, sides / 4);  // rings per hemisphere, equator included
        int rings = 0;
        for (int i = 1; i <= lat; ++i, ++rings) {
          const double th = i * 0.5 * M_PI / lat;
          add_ring(r * std::sin(th), r * std::sin(th), y0 - r * std::cos(th));
        }
        for (int i = lat; i >= 1; --i, ++rings) {
          const double th = i * 0.5 * M_PI / lat;
          add_ring(r * std::sin(th), r * std::sin(th), y1 + r * std::cos(th));
        }
        for (int i = 0; i + 1 < rings; ++i) stitch(i * sides, (i + 1) * sides);
        const int pole0 = static_cast<int>(m.vertices.size());
        m.vertices.emplace_back(0, 0, 0);
        m.vertices.emplace_back(0, L, 0);
        fan(pole0, 0);
        fan(pole0 + 1, (rings - 1) * sides);
        lo = y0;
        hi = y1;
        break;
      }
    }
    // Orient every face outward: its normal must point away from the nearest axis point.
    for (auto& f : m.faces) {
      const Vec3 &v0 = m.vertices[f[0]], &v1 = m.vertices[f[1]], &v2 = m.vertices[f[2]];
      const Vec3 c = (v0 + v1 + v2) / 3.0;
      const Vec3 ref(0.0, std::clamp(c.y(), lo, hi), 0.0);
      if ((v1 - v0).cross(v2 - v0).dot(c - ref) < 0.0) std::swap(f[1], f[2]);
    }
  }
}

void BodyRaster::render(const Model& model, const Data& data, const Camera& camera) {
  if (model.size() != meshes_.size())
    throw std::invalid_argument("BodyRaster::render: the raster was made for a model with " +
                                std::to_string(meshes_.size()) + " segments, not " + std::to_string(model.size()));
  if (camera.width <= 0 || camera.height <= 0) throw std::invalid_argument("BodyRaster::render: empty camera image");
  if (camera.width != width_ || camera.height != height_) {
    width_ = camera.width;
    height_ = camera.height;
    depth_.assign(static_cast<std::size_t>(width_) * height_, kInf);
    label_.assign(static_cast<std::size_t>(width_) * height_, -1);
  } else {
    for (int y = y0; y < y1; ++y) {
      std::fill_n(depth_.begin() + static_cast<std::size_t>(y) * width_ + x0, x1 - x0, kInf);
      std::fill_n(label_.begin() + static_cast<std::size_t>(y) * width_ + x0, x1 - x0, std::int16_t(-1));
    }
  }
  int bx0 = width_, by0 = height_, bx1 = 0, by1 = 0;
  const double f = camera.f, cx = camera.cx, cy = camera.cy;
  for (std::size_t k = 0; k < meshes_.size(); ++k) {
    const Mesh& mesh = meshes_[k];
    const Isometry3 cam_from_segment = camera.cam_from_world * data.world_from_segment[k];
    scratch_cam_.resize(mesh.vertices.size());
    for (std::size_t i = 0; i < mesh.vertices.size(); ++i) scratch_cam_[i] = cam_from_segment * mesh.vertices[i];
    const std::int16_t lab = static_cast<std::int16_t>(k);
    for (const auto& face : mesh.faces) {
      const Vec3 &p0 = scratch_cam_[face[0]], &p1 = scratch_cam_[face[1]], &p2 = scratch_cam_[face[2]];
      if (p0.z() < kNear || p1.z() < kNear || p2.z() < kNear) continue;
      if ((p1 - p0).cross(p2 - p0).dot(p0) >= 0.0) continue;  // back-facing
      const double X0 = f * p0.x() / p0.z() + cx, Y0 = f * p0.y() / p0.z() + cy;
      const double X1 = f * p1.x() / p1.z() + cx, Y1 = f * p1.y() / p1.z() + cy;
      const double X2 = f * p2.x() / p2.z() + cx, Y2 = f * p2.y() / p2.z() + cy;
      const double area = (X1 - X0) * (Y2 - Y0) - (X2 - X0) * (Y1 - Y0);
      if (std::abs(area) < 1e-12) continue;
      const int xa = std::max(0, static_cast<int>(std::ceil(std::min({X0, X1, X2}))));
      const int xb = std::min(width_ - 1, static_cast<int>(std::floor(std::max({X0, X1, X2}))));
      const int ya = std::max(0, static_cast<int>(std::ceil(std::min({Y0, Y1, Y2}))));
      const int yb = std::min(height_ - 1, static_cast<int>(std::floor(std::max({Y0, Y1, Y2}))));
      if (xa > xb || ya > yb) continue;
      const double inv_area = 1.0 / area;
      const double w0 = 1.0 / p0.z(), w1 = 1.0 / p1.z(), w2 = 1.0 / p2.z();
      // Barycentric weights are affine in (x, y): l_i = A_i x + B_i y + C_i.
      const double A0 = (Y1 - Y2) * inv_area, B0 = (X2 - X1) * inv_area, C0 = (X1 * Y2 - X2 * Y1) * inv_area;
      const double A1 = (Y2 - Y0) * inv_area, B1 = (X0 - X2) * inv_area, C1 = (X2 * Y0 - X0 * Y2) * inv_area;
      const double Aw = A0 * w0 + A1 * w1 + (-A0 - A1) * w2;
      bool drew = false;
      for (int y = ya; y <= yb; ++y) {
        // The row's span where all three barycentric weights are >= 0 (work ~ covered pixels,
        // not the bounding box: limb triangles are long slivers).
        const double c0 = B0 * y + C0, c1 = B1 * y + C1, c2 = 1.0 - c0 - c1, A2 = -A0 - A1;
        double lo = xa, hi = xb;
        bool empty = false;
        auto clip = [&](double A, double c) {
          if (A > 1e-15) lo = std::max(lo, (-c - 1e-9) / A);
          else if (A < -1e-15) hi = std::min(hi, (-c - 1e-9) / A);
          else if (c < -1e-9) empty = true;
        };
        clip(A0, c0);
        clip(A1, c1);
        clip(A2, c2);
        if (empty || lo > hi) continue;
        const int xs = static_cast<int>(std::ceil(lo)), xe = static_cast<int>(std::floor(hi));
        double inv_z = (A0 * xs + c0) * w0 + (A1 * xs + c1) * w1 + (A2 * xs + c2) * w2;
        float* drow = depth_.data() + static_cast<std::size_t>(y) * width_;
        std::int16_t* lrow = label_.data() + static_cast<std::size_t>(y) * width_;
        for (int x = xs; x <= xe; ++x, inv_z += Aw) {
          const float z = static_cast<float>(1.0 / inv_z);
          if (z < drow[x]) {
            drow[x] = z;
            lrow[x] = lab;
            drew = true;
          }
        }
      }
      if (drew) {
        bx0 = std::min(bx0, xa);
        by0 = std::min(by0, ya);
        bx1 = std::max(bx1, xb + 1);
        by1 = std::max(by1, yb + 1);
      }
    }
  }
  // Remember the union with the previous box only as the box to clear next time.
  if (bx0 < bx1) {
    x0 = bx0;
    y0 = by0;
    x1 = bx1;
    y1 = by1;
  } else {
    x0 = y0 = x1 = y1 = 0;
  }
}

bool BodyRaster::surface_at(const Data& data, const Camera& camera, int x, int y, int& segment, Vec3& p_segment,
                            double& depth) const {
  if (x < 0 || y < 0 || x >= width_ || y >= height_) return false;
  const int lab = label_at(x, y);
  if (lab < 0) return false;
  segment = lab;
  depth = depth_at(x, y);
  const Vec3 p_cam(depth * (x - camera.cx) / camera.f, depth * (y - camera.cy) / camera.f, depth);
  p_segment = (camera.cam_from_world * data.world_from_segment[lab]).inverse() * p_cam;
  return true;
}

// ---------------------------------------------------------------------------------------------
// Visibility

void visible_points(const Model& model, const Data& data, const Camera& camera,
                    const std::vector<SurfaceSample>& samples, const BodyRaster& raster,
                    const VisibilityOptions& options, std::vector<VisiblePoint>& out) {
  out.clear();
  if (raster.width() != camera.width || raster.height() != camera.height)
    throw std::invalid_argument("visible_points: raster was rendered at another resolution than the camera");
  const Vec3 centre = camera.center_world();
  const int w = camera.width, h = camera.height, m = std::max(options.silhouette_margin, 0);
  const int nseg = static_cast<int>(model.size());
  for (const SurfaceSample& s : samples) {
    if (s.segment < 0 || s.segment >= nseg) throw std::invalid_argument("visible_points: sample segment out of range");
    const Isometry3& W = data.world_from_segment[s.segment];
    const Vec3 p = W * s.p_segment;
    const Vec3 n = W.linear() * s.n_segment;
    const Vec3 ray = p - centre;
    const double cos_view = n.dot(ray) / ray.norm();
    if (cos_view >= 0.0) continue;  // faces away from the camera
    const Vec3 pc = camera.cam_from_world * p;
    if (pc.z() <= kNear) continue;
    const double X = camera.f * pc.x() / pc.z() + camera.cx, Y = camera.f * pc.y() / pc.z() + camera.cy;
    const int ix = static_cast<int>(std::lround(X)), iy = static_cast<int>(std::lround(Y));
    if (ix < 0 || iy < 0 || ix >= w || iy >= h) continue;
    const float zb = raster.depth_at(ix, iy);
    if (pc.z() > zb + options.depth_tolerance) continue;  // hidden behind a nearer solid
    bool edge = -cos_view < options.grazing_cos || !std::isfinite(zb);
    // Any background or depth jump within the margin square makes it a silhouette point.
    if (!edge && m > 0) {
      if (ix < m || iy < m || ix + m >= w || iy + m >= h) {
        edge = true;
      } else {
        for (int qy = iy - m; qy <= iy + m && !edge; ++qy) {
          const float* row = raster.depth().data() + static_cast<std::size_t>(qy) * w;
          for (int qx = ix - m; qx <= ix + m; ++qx)
            if (!(std::abs(row[qx] - zb) <= options.depth_jump)) {  // also true for +inf
              edge = true;
              break;
            }
        }
      }
    }
    if (edge && options.drop_silhouette) continue;
    VisiblePoint v;
    v.segment = s.segment;
    v.p_segment = s.p_segment;
    v.p_world = p;
    v.pixel = Eigen::Vector2d(X, Y);
    v.depth = pc.z();
    v.near_silhouette = edge;
    out.push_back(v);
  }
}

// ---------------------------------------------------------------------------------------------
// The tracker's sample points

PointSampler::PointSampler(const Model& model, const SamplerSettings& settings) : s_(settings), raster_(model, 16) {
  options_.drop_silhouette = true;
  options_.grazing_cos = settings.min_facing;
}

const std::vector<VisiblePoint>& PointSampler::sample(const Model& model, const Data& data, const Camera& camera) {
  sample_surface(model, data, camera, s_.points_per_pixel, samples_, s_.min_segment_points);
  // The z-buffer at a reduced resolution is enough to decide occlusion and costs its pixel area.
  const double scale = std::min(1.0, double(s_.raster_width) / std::max(camera.width, 1));
  const Camera small = level_camera(camera, scale);
  small_ = small;
  raster_.render(model, data, small);
  // A slanted surface's depth changes across one z-buffer pixel: the tolerance grows with it.
  const double z_body = (small.cam_from_world * data.world_from_segment[0].translation()).z();
  options_.depth_tolerance = 0.01 + 2.0 * std::max(z_body, 0.1) / small.f;
  options_.silhouette_margin = 1;
  visible_points(model, data, small, samples_, raster_, options_, all_);
  const std::size_t m = all_.size();
  const std::size_t want = s_.max_points > 0 ? std::min<std::size_t>(m, s_.max_points) : m;
  out_.clear();
  out_.reserve(want);
  for (std::size_t j = 0; j < want; ++j) out_.push_back(all_[(j * m) / want]);
  return out_;
}

const std::vector<VisiblePoint>& PointSampler::contour(const Model& model, const Data& data, const Camera& camera,
                                                       int max_points) {
  const double scale = std::min(1.0, double(s_.raster_width) / std::max(camera.width, 1));
  const Camera small = level_camera(camera, scale);
  small_ = small;
  raster_.render(model, data, small);
  all_.clear();
  const int W = raster_.width(), H = raster_.height();
  // outside the z-buffer is not background: a body cut by the frame edge has no outline there
  auto background = [&](int x, int y) { return x >= 0 && y >= 0 && x < W && y < H && raster_.label_at(x, y) < 0; };
  for (int y = raster_.y0; y < raster_.y1; ++y)
    for (int x = raster_.x0; x < raster_.x1; ++x) {
      if (raster_.label_at(x, y) < 0) continue;
      if (!background(x - 1, y) && !background(x + 1, y) && !background(x, y - 1) && !background(x, y + 1)) continue;
      VisiblePoint v;
      double z;
      if (!raster_.surface_at(data, small, x, y, v.segment, v.p_segment, z)) continue;
      v.p_world = data.world_from_segment[v.segment] * v.p_segment;
      v.depth = z;
      all_.push_back(v);
    }
  const std::size_t m = all_.size();
  const std::size_t want = max_points > 0 ? std::min<std::size_t>(m, std::size_t(max_points)) : m;
  contour_.clear();
  for (std::size_t j = 0; j < want; ++j) contour_.push_back(all_[(j * m) / want]);
  return contour_;
}

bool PointSampler::seen(const Vec3& p_world, int segment) const {
  const Vec3 pc = small_.cam_from_world * p_world;
  if (pc.z() <= 1e-3) return false;
  const int x = int(std::lround(small_.f * pc.x() / pc.z() + small_.cx));
  const int y = int(std::lround(small_.f * pc.y() / pc.z() + small_.cy));
  if (x < 0 || y < 0 || x >= raster_.width() || y >= raster_.height()) return false;
  return raster_.label_at(x, y) == segment && pc.z() <= raster_.depth_at(x, y) + options_.depth_tolerance;
}

}  // namespace reenact

// Swept-sphere distances for the interference check.
#include "reenact/collision.hpp"

#include <algorithm>
#include <cmath>

namespace reenact {

SweptSphere swept_sphere_of(const Solid& solid, const Isometry3& world_from_segment) {
  const double L = std::max(solid.length, 0.0);
  double r0 = 0.5 * (solid.radii_base.x() + solid.radii_base.y());
  double r1 = 0.5 * (solid.radii_tip.x() + solid.radii_tip.y());
  double y0, y1;
  switch (solid.type) {
    case SolidType::Ellipsoid:
      r1 = r0;
      [[fallthrough]];
    case SolidType::TaperedCylinder:
      y0 = r0;
      y1 = L - r1;
      break;
    case SolidType::Capsule:
    default:
      r0 = r1 = std::min(solid.radii_base.x(), 0.5 * L);
      y0 = r0;
      y1 = L - r1;
      break;
  }
  if (y1 < y0) {  // shorter than its diameter: a sphere (cone) at the middle
    y0 = y1 = 0.5 * L;
    r0 = r1 = std::max(0.5 * (r0 + r1), 0.0);
  }
  SweptSphere s;
  s.a = world_from_segment * Vec3(0, y0, 0);
  s.b = world_from_segment * Vec3(0, y1, 0);
  s.ra = r0;
  s.rb = r1;
  return s;
}

void closest_points_segments(const Vec3& p0, const Vec3& p1, const Vec3& q0, const Vec3& q1, double& s, double& t) {
  const Vec3 d1 = p1 - p0, d2 = q1 - q0, r = p0 - q0;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  constexpr double eps = 1e-18;
  if (a <= eps && e <= eps) {
    s = t = 0.0;
    return;
  }
  if (a <= eps) {
    s = 0.0;
    t = std::clamp(f / e, 0.0, 1.0);
    return;
  }
  const double c = d1.dot(r);
  if (e <= eps) {
    t = 0.0;
    s = std::clamp(-c / a, 0.0, 1.0);
    return;
  }
  const double b = d1.dot(d2), denom = a * e - b * b;
  // Closest point of the infinite lines, clamped to [0, 1] on the first segment; parallel
  // segments (denom ~ 0) take s = 0 and let t settle it.
  s = denom > 1e-14 * a * e ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
  t = (b * s + f) / e;
  if (t < 0.0) {
    t = 0.0;
    s = std::clamp(-c / a, 0.0, 1.0);
  } else if (t > 1.0) {
    t = 1.0;
    s = std::clamp((b - c) / a, 0.0, 1.0);
  }
}

double swept_sphere_distance(const SweptSphere& A, const SweptSphere& B, Vec3* closest_a, Vec3* closest_b) {
  double s, t;
  closest_points_segments(A.a, A.b, B.a, B.b, s, t);
  const Vec3 ca = A.a + s * (A.b - A.a), cb = B.a + t * (B.b - B.a);
  const double ra = A.ra + s * (A.rb - A.ra), rb = B.ra + t * (B.rb - B.ra);
  const Vec3 d = cb - ca;
  const double len = d.norm();
  if (closest_a || closest_b) {
    const Vec3 u = len > 1e-12 ? Vec3(d / len) : Vec3::UnitZ();
    if (closest_a) *closest_a = ca + ra * u;
    if (closest_b) *closest_b = cb - rb * u;
  }
  return len - ra - rb;
}

double solid_distance(const Solid& a, const Isometry3& world_from_a, const Solid& b, const Isometry3& world_from_b,
                      Vec3* closest_a, Vec3* closest_b) {
  return swept_sphere_distance(swept_sphere_of(a, world_from_a), swept_sphere_of(b, world_from_b), closest_a,
                               closest_b);
}

double point_solid_distance(const Vec3& p_world, const Solid& solid, const Isometry3& world_from_segment) {
  SweptSphere point;
  point.a = point.b = p_world;
  return swept_sphere_distance(swept_sphere_of(solid, world_from_segment), point);
}

void body_distances(const Model& model_a, const Data& data_a, const Model& model_b, const Data& data_b, MatX& out) {
  const std::size_t na = model_a.size(), nb = model_b.size();
  out.resize(static_cast<Eigen::Index>(na), static_cast<Eigen::Index>(nb));
  // Swept spheres of B once.
  std::vector<SweptSphere> sb(nb);
  for (std::size_t j = 0; j < nb; ++j) sb[j] = swept_sphere_of(model_b.segments[j].solid, data_b.world_from_segment[j]);
  for (std::size_t i = 0; i < na; ++i) {
    const SweptSphere sa = swept_sphere_of(model_a.segments[i].solid, data_a.world_from_segment[i]);
    for (std::size_t j = 0; j < nb; ++j) out(i, j) = swept_sphere_distance(sa, sb[j]);
  }
}

}  // namespace reenact

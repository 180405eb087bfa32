// Collision primitives for the interference check (DESIGN.md 5): every solid is approximated by
// a "cone-capsule" — a line segment swept by a sphere whose radius varies linearly along it —
// and distances between those are computed from the exact closest points of the two segments.
#pragma once

#include "reenact/kinematics.hpp"

namespace reenact {

// World-space swept sphere: axis a -> b, radius ra at a, rb at b.
struct SweptSphere {
  Vec3 a = Vec3::Zero(), b = Vec3::Zero();
  double ra = 0.0, rb = 0.0;
};

// The swept sphere standing in for a solid: radius = mean of the (x, z) half-axes at each end;
// the axis is shortened by the end radii so the capsule spans the solid's length
// (ellipsoid: constant radius; a solid shorter than its diameter becomes a sphere at its centre).
SweptSphere swept_sphere_of(const Solid& solid, const Isometry3& world_from_segment);

// Closest points of segments [p0, p1] and [q0, q1]: parameters s, t in [0, 1]. Exact, handles
// parallel and degenerate (point) segments.
void closest_points_segments(const Vec3& p0, const Vec3& p1, const Vec3& q0, const Vec3& q1, double& s, double& t);

// Signed distance between two swept spheres: |c_a - c_b| - r_a(s) - r_b(t) at the closest axis
// points; negative = interpenetration (about the overlap depth). closest_a/b: surface points.
double swept_sphere_distance(const SweptSphere& A, const SweptSphere& B, Vec3* closest_a = nullptr,
                             Vec3* closest_b = nullptr);

double solid_distance(const Solid& a, const Isometry3& world_from_a, const Solid& b, const Isometry3& world_from_b,
                      Vec3* closest_a = nullptr, Vec3* closest_b = nullptr);

// Signed distance from a world point to a solid's swept sphere.
double point_solid_distance(const Vec3& p_world, const Solid& solid, const Isometry3& world_from_segment);

// All segment pairs between two posed models (forward_kinematics done): out(i, j) = signed
// distance between segment i of A and segment j of B. With the same model/data twice this is
// the self-distance matrix (the diagonal and parent/child pairs then overlap by construction).
void body_distances(const Model& model_a, const Data& data_a, const Model& model_b, const Data& data_b, MatX& out);

}  // namespace reenact

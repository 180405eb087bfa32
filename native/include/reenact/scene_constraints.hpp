// Scene constraints of seed §3.2 (eq. 14): a model point's position, velocity or acceleration
// held against a plane, `d^T qdot = c`, each active over a frame range, hard or weighted.
#pragma once

#include "reenact/kinematics.hpp"

#include <climits>
#include <functional>
#include <string>
#include <vector>

namespace reenact {

enum class SceneQuantity { Position, Velocity, Acceleration };

// normal . x(p) = offset, where x is the point's position (metres), velocity (metres per frame:
// p_t - p_{t-1}) or acceleration (p_{t+1} - 2 p_t + p_{t-1}), all in world coordinates.
//  - foot on the floor:      Position,     normal (0,0,1), offset = floor height
//  - straight-line walk:     Velocity,     normal = the horizontal direction across the path, 0
//  - constant speed:         Acceleration, normal = the walking direction, 0
struct SceneConstraint {
  std::string name;
  int segment = 0;
  Vec3 p_segment = Vec3::Zero();  // the constrained point, in the segment frame
  SceneQuantity quantity = SceneQuantity::Position;
  Vec3 normal = Vec3::UnitZ();    // unit, world
  double offset = 0.0;
  int first_frame = INT_MIN, last_frame = INT_MAX;  // active range, inclusive
  double weight = 0.0;            // 0: hard (KKT); > 0: weighted, in "equivalent sample points"
  // Optional plane per frame / per point (moving or curved surfaces): given the point's current
  // world position and the frame, sets normal and offset. Called from the solver thread.
  std::function<void(const Vec3& p_world, int frame, Vec3& normal, double& offset)> surface;

  bool active(int frame) const { return frame >= first_frame && frame <= last_frame; }
  // The plane at this point and frame (calls `surface` when set).
  void plane(const Vec3& p_world, int frame, Vec3& n, double& h) const;
};

// Throws std::invalid_argument naming the constraint when a field is unusable for `model`.
void validate(const SceneConstraint& c, const Model& model);

// One linearised constraint row on the increment of the pose at `frame` (q <- q (+) delta):
// d . delta = e, with e the current violation with sign (0 when satisfied).
struct ConstraintRow {
  Eigen::RowVectorXd d;
  double e = 0.0;
  double weight = 0.0;  // 0 hard
};

// Rows of all constraints active at `frame` for the pose in `data` (forward_kinematics done),
// given the same point's world positions at the neighbouring frames the quantity needs:
// prev = frame - dir, prev2 = frame - 2 dir (dir = +1 forward tracking, -1 backward); a null
// pointer means that frame's pose is unknown and the constraint is skipped.
void constraint_rows(const Model& model, const Data& data, const std::vector<SceneConstraint>& cons,
                     int frame, int dir, const Data* prev, const Data* prev2,
                     std::vector<ConstraintRow>& rows);

// World position of a constraint's point at a pose (data after forward_kinematics).
inline Vec3 constraint_point(const SceneConstraint& c, const Data& data) {
  return data.world_from_segment[c.segment] * c.p_segment;
}

// min 0.5 x^T H x - b^T x subject to D x = e (rows of D linearly independent as far as they
// go; dependent ones are dropped by the rank-revealing factorisation). Null-space method.
VecX solve_equality_constrained(const MatX& H, const VecX& b, const MatX& D, const VecX& e);

}  // namespace reenact

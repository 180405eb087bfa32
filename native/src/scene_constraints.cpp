#include "reenact/scene_constraints.hpp"

#include <Eigen/Cholesky>
#include <Eigen/QR>

#include <cmath>
#include <stdexcept>

namespace reenact {

void SceneConstraint::plane(const Vec3& p_world, int frame, Vec3& n, double& h) const {
  n = normal;
  h = offset;
  if (surface) surface(p_world, frame, n, h);
  const double len = n.norm();
  if (len > 0) n /= len;
}

void validate(const SceneConstraint& c, const Model& model) {
  const std::string who = "scene constraint '" + c.name + "'";
  if (c.segment < 0 || c.segment >= static_cast<int>(model.size()))
    throw std::invalid_argument(who + ": segment " + std::to_string(c.segment) + " is not in the model");
  if (!c.p_segment.allFinite()) throw std::invalid_argument(who + ": point is not finite");
  if (!c.normal.allFinite() || c.normal.norm() < 1e-9)
    throw std::invalid_argument(who + ": normal must be a non-zero finite vector");
  if (!std::isfinite(c.offset)) throw std::invalid_argument(who + ": offset is not finite");
  if (!(c.weight >= 0.0) || !std::isfinite(c.weight))
    throw std::invalid_argument(who + ": weight must be >= 0 (0 = hard)");
  if (c.first_frame > c.last_frame) throw std::invalid_argument(who + ": first_frame > last_frame");
}

void constraint_rows(const Model& model, const Data& data, const std::vector<SceneConstraint>& cons,
                     int frame, int dir, const Data* prev, const Data* prev2,
                     std::vector<ConstraintRow>& rows) {
  rows.clear();
  MatX J(3, model.nv);
  for (const SceneConstraint& c : cons) {
    if (!c.active(frame)) continue;
    const Vec3 p = constraint_point(c, data);
    Vec3 x = Vec3::Zero();
    switch (c.quantity) {
      case SceneQuantity::Position: x = p; break;
      case SceneQuantity::Velocity:
        if (!prev) continue;
        // Velocity forward in time: (p_t - p_{t-1}); tracking backward, the known frame is t+1.
        x = dir * (p - constraint_point(c, *prev));
        break;
      case SceneQuantity::Acceleration:
        if (!prev || !prev2) continue;
        x = p - 2.0 * constraint_point(c, *prev) + constraint_point(c, *prev2);
        break;
    }
    Vec3 n;
    double h;
    c.plane(p, frame, n, h);
    point_jacobian(model, data, c.segment, p, J);
    ConstraintRow row;
    const double s = (c.quantity == SceneQuantity::Velocity) ? dir : 1.0;
    row.d = s * (n.transpose() * J);
    row.e = h - n.dot(x);
    row.weight = c.weight;
    rows.push_back(std::move(row));
  }
}

VecX solve_equality_constrained(const MatX& H, const VecX& b, const MatX& D, const VecX& e) {
  const Eigen::Index n = H.rows();
  if (D.rows() == 0) return H.ldlt().solve(b);
  // D^T = Q R: particular solution in range(D^T), free part in the null space Z.
  Eigen::ColPivHouseholderQR<MatX> qr(D.transpose());
  qr.setThreshold(1e-9);
  const Eigen::Index r = qr.rank();
  const MatX Q = qr.householderQ() * MatX::Identity(n, n);
  // Minimum-norm solution of D x0 = e (least squares when rows conflict).
  const VecX x0 = D.completeOrthogonalDecomposition().solve(e);
  if (r >= n) return x0;
  const MatX Z = Q.rightCols(n - r);
  const MatX Hz = Z.transpose() * H * Z;
  const VecX bz = Z.transpose() * (b - H * x0);
  const VecX y = Hz.ldlt().solve(bz);
  return x0 + Z * y;
}

}  // namespace reenact

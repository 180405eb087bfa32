#include "reenact/align.hpp"

#include <Eigen/Cholesky>

#include <cmath>
#include <stdexcept>

namespace reenact {

namespace {

// Reprojection residuals (2 per observation, weighted) plus the prior; J when wanted.
double evaluate(const Model& model, Data& data, const Camera& cam, const Pose& start, const Pose& q,
                const std::vector<JointObservation>& joints, const AlignSettings& s, const VecX& prior_scale,
                MatX* JtJ, VecX* Jtr, double* reproj_sq) {
  const int nv = model.nv;
  forward_kinematics(model, data, q);
  MatX J3(3, nv);
  double cost = 0, rep = 0;
  if (JtJ) {
    JtJ->setZero(nv, nv);
    Jtr->setZero(nv);
  }
  for (const JointObservation& o : joints) {
    const Vec3 p = data.world_from_segment[o.segment] * o.p_segment;
    const Vec3 pc = cam.cam_from_world * p;
    if (pc.z() <= 1e-3) {
      cost += 1e6;  // behind the camera: a pose to step away from
      continue;
    }
    const Eigen::Vector2d uv(cam.f * pc.x() / pc.z() + cam.cx, cam.f * pc.y() / pc.z() + cam.cy);
    const Eigen::Vector2d r = uv - o.pixel;
    rep += r.squaredNorm();
    cost += o.weight * r.squaredNorm();
    if (JtJ) {
      point_jacobian(model, data, o.segment, p, J3);
      const Eigen::Matrix<double, 2, Eigen::Dynamic> P = pixel_jacobian(cam, p, J3);
      JtJ->noalias() += o.weight * P.transpose() * P;
      Jtr->noalias() += o.weight * P.transpose() * r;
    }
  }
  const VecX d = difference(model, start, q);
  cost += s.prior_weight * d.dot(prior_scale.cwiseProduct(d));
  if (JtJ) {
    JtJ->diagonal() += s.prior_weight * prior_scale;
    *Jtr += s.prior_weight * prior_scale.cwiseProduct(d);
  }
  if (reproj_sq) *reproj_sq = rep;
  return cost;
}

int lm(const Model& model, const Camera& camera, const Pose& start, const std::vector<JointObservation>& joints,
       const AlignSettings& s, Pose& q, double& rep) {
  const int nv = model.nv;
  Data data(model);
  // The prior in pixels: a DOF's change is weighed by how far it moves the body in the image,
  // (f / z * lever arm)^2, so prior_weight is a ratio of pixel errors.
  forward_kinematics(model, data, start);
  const double z = std::max(0.3, (camera.cam_from_world * data.world_from_segment[0].translation()).z());
  const double px_per_m = camera.f / z;
  VecX scale(nv);
  for (std::size_t k = 0; k < model.size(); ++k) {
    const Segment& seg = model.segments[k];
    // Lever arm: the segment and everything below it (subtree extent), at least 5 cm.
    double lever = 0.05;
    for (std::size_t j = k; j < model.size(); ++j) {
      bool below = false;
      for (int a : model.support[j]) below = below || a == int(k);
      if (!below) continue;
      const Vec3 tip = data.world_from_segment[j] * Vec3(0, seg.solid.length * 0 + model.segments[j].solid.length, 0);
      lever = std::max(lever, (tip - data.world_from_segment[k].translation()).norm());
    }
    if (seg.joint == JointType::Root) {
      scale.segment<3>(seg.idx_v).setConstant(px_per_m * px_per_m);
      scale.segment<3>(seg.idx_v + 3).setConstant(std::pow(px_per_m * 0.5, 2));
    } else {
      scale.segment(seg.idx_v, seg.nv).setConstant(std::pow(px_per_m * lever, 2));
    }
  }
  MatX H(nv, nv);
  VecX g(nv);
  double cost = evaluate(model, data, camera, start, q, joints, s, scale, &H, &g, &rep);
  double lambda = 1e-3;
  int it = 0;
  for (; it < s.iterations; ++it) {
    MatX A = H;
    A.diagonal() += lambda * H.diagonal() + VecX::Constant(nv, 1e-9);
    VecX step = -A.ldlt().solve(g);
    const Segment& root = model.segments[0];
    if (s.fix_root_translation) step.segment<3>(root.idx_v).setZero();
    if (s.fix_root_rotation) step.segment<3>(root.idx_v + 3).setZero();
    if (!step.allFinite()) break;
    Pose trial = integrate(model, q, step);
    clamp_to_limits(model, trial);
    MatX H2(nv, nv);
    VecX g2(nv);
    double rep2 = 0;
    const double c2 = evaluate(model, data, camera, start, trial, joints, s, scale, &H2, &g2, &rep2);
    if (c2 < cost) {
      const double gain = (cost - c2) / std::max(cost, 1e-12);
      q = trial;
      cost = c2;
      H = H2;
      g = g2;
      rep = rep2;
      lambda = std::max(lambda / 3, 1e-9);
      if (gain < s.tolerance) break;
    } else {
      lambda *= 5;
      if (lambda > 1e8) break;
    }
  }
  return it;
}

}  // namespace

AlignResult align_to_2d(const Model& model, const Camera& camera, const Pose& start,
                        const std::vector<JointObservation>& joints, const AlignSettings& s) {
  camera.validate();
  if (start.rotations.size() != model.size())
    throw std::invalid_argument("align: start pose has " + std::to_string(start.rotations.size()) +
                                " rotations, model has " + std::to_string(model.size()) + " segments");
  if (joints.empty()) throw std::invalid_argument("align: no 2D joints given");
  // Off the image is fine for the solver (the markers pull the body in); behind the camera is not.
  if (landmarks_in_view(model, start, camera, /*in_front_only=*/true) == 0)
    throw std::invalid_argument("align: the start pose is outside the camera view (behind the camera); "
                                "place the armature in front of the camera first");
  for (std::size_t i = 0; i < joints.size(); ++i) {
    const JointObservation& o = joints[i];
    if (o.segment < 0 || o.segment >= int(model.size()))
      throw std::invalid_argument("align: joint " + std::to_string(i) + " is on segment " + std::to_string(o.segment) +
                                  ", not in the model");
    if (!o.pixel.allFinite() || !o.p_segment.allFinite() || !(o.weight >= 0))
      throw std::invalid_argument("align: joint " + std::to_string(i) + " has a non-finite position or weight");
  }
  // Two passes: the prior at full weight picks the solution nearest the start (against depth
  // flips), then a much weaker prior lets the 2D joints decide the rest.
  AlignResult out;
  Pose q = start;
  clamp_to_limits(model, q);
  double rep = 0;
  int it = 0;
  for (const double pw : {s.prior_weight, s.prior_weight * s.refine_prior_factor}) {
    AlignSettings pass = s;
    pass.prior_weight = pw;
    it += lm(model, camera, start, joints, pass, q, rep);
  }
  out.pose = q;
  out.iterations = it;
  out.rms_px = std::sqrt(rep / joints.size());
  return out;
}

}  // namespace reenact

#include "reenact/frame_tracker.hpp"

#include <Eigen/Cholesky>

#include <algorithm>
#include <cmath>
#include <limits>

namespace reenact {

FrameTracker::FrameTracker(const Model& model, const TrackSettings& settings)
    : model_(model), s_(settings), sampler_(model, sampler_settings(settings)), data_src_(model), data_cur_(model),
      data_prev_(model), data_tmp_(model) {
  const int cap = std::max(settings.max_points, 16);
  seg_.resize(cap);
  pw_.resize(cap, 3);
  tmpl_.resize(cap);
  tgx_.resize(cap);
  tgy_.resize(cap);
  ex_.resize(cap);
  ey_.resize(cap);
  r_.resize(cap);
  w_.resize(cap);
  A_.resize(cap, model.nv);
}


namespace {

// Mean w |grad|^2 over the weighted points: what one photometric point is worth.
double mean_strength(const VecX& ex, const VecX& ey, const VecX& w, int n) {
  double s = 0, sw = 0;
  for (int i = 0; i < n; ++i) s += w[i] * (ex[i] * ex[i] + ey[i] * ey[i]), sw += w[i];
  return sw > 0 ? s / sw : 0.0;
}

}  // namespace

FrameEstimate FrameTracker::estimate(const FramePyramid& src, const FramePyramid& dst, const Camera& cam_src,
                                     const Camera& cam_dst, const Pose& pose_src, int frame_src, int frame_dst,
                                     const Pose* prev, const std::vector<SceneConstraint>& cons,
                                     const std::vector<JointTrack2D>& tracks,
                                     const std::vector<JointTrack2D>* detections) {
  const int nv = model_.nv;
  const int dir = frame_dst > frame_src ? 1 : -1;
  forward_kinematics(model_, data_src_, pose_src);
  const std::vector<VisiblePoint>& visible = sampler_.sample(model_, data_src_, cam_src);
  VecX v_pred = VecX::Zero(nv);
  if (prev) {
    v_pred = s_.velocity_decay * difference(model_, *prev, pose_src);
    forward_kinematics(model_, data_prev_, *prev);
  }
  Pose cur = integrate(model_, pose_src, v_pred);
  clamp_to_limits(model_, cur);

  FrameEstimate out;
  out.H = MatX::Zero(nv, nv);
  const int levels = std::max(1, std::min<int>({s_.pyramid_levels, int(src.levels.size()), int(dst.levels.size())}));
  double lambda = s_.damping;
  std::vector<ConstraintRow> rows;
  MatX J3(3, nv), H(nv, nv);
  VecX g(nv);
  const int finest = std::min(std::max(finest_, 0), levels - 1);
  for (int L = levels - 1; L >= finest; --L) {
    const ImageLevel& Is = src.levels[L];
    const ImageLevel& Id = dst.levels[L];
    const Camera cs = level_camera(cam_src, Is.scale), cd = level_camera(cam_dst, Id.scale);
    // Template: intensities and gradients at the source pose. Coarse levels use fewer points.
    const int stride = 1 << L;
    const double gmin = s_.min_gradient / Is.scale;
    int n = 0;
    thread_local std::vector<Vec3> p_seg;
    p_seg.resize(visible.size());
    for (std::size_t i = 0; i < visible.size(); i += stride) {
      const VisiblePoint& sp = visible[i];
      const Vec3 pw = data_src_.world_from_segment[sp.segment] * sp.p_segment;
      const Vec3 pc = cs.cam_from_world * pw;
      float v[3];
      if (!Is.sample(cs.f * pc.x() / pc.z() + cs.cx, cs.f * pc.y() / pc.z() + cs.cy, v)) continue;
      if (double(v[1]) * v[1] + double(v[2]) * v[2] < gmin * gmin) continue;
      seg_[n] = sp.segment;
      p_seg[n] = sp.p_segment;
      tmpl_[n] = v[0];
      tgx_[n] = v[1];
      tgy_[n] = v[2];
      ++n;
    }
    if (n < 8) continue;
    Tukey loss;  // its scale is chosen once per level, from the first residuals
    double cost_best = std::numeric_limits<double>::infinity();
    // With hard scene constraints each step is a projected (KKT) step; the photometric cost alone
    // cannot judge it, so no step is rejected and the last iterate is kept.
    bool constrained = false;
    Pose best = cur;
    VecX delta_best;
    MatX H_best;
    VecX g_best;
    // Detections: labels decided on the pose this level starts from; their weight unit (the
    // photometric strength per point) fixed at the level's first iteration so costs compare.
    const bool with_dets = detections && !detections->empty();
    std::vector<int> det_source;
    if (with_dets) {
      forward_kinematics(model_, data_cur_, cur);
      det_source = resolve_detection_labels(model_, data_cur_, cam_dst, *detections, frame_dst, s_);
    }
    double det_unit = -1;
    MatX Hd;
    VecX gd;
    const int iters = std::max(1, iters_ > 0 ? iters_ : s_.iterations);
    for (int it = 0; it <= iters; ++it) {
      forward_kinematics(model_, data_cur_, cur);
      for (int i = 0; i < n; ++i) {
        const Vec3 pw = data_cur_.world_from_segment[seg_[i]] * p_seg[i];
        pw_.row(i) = pw.transpose();
        const Vec3 pc = cd.cam_from_world * pw;
        float v[3];
        if (pc.z() > 1e-3 && Id.sample(cd.f * pc.x() / pc.z() + cd.cx, cd.f * pc.y() / pc.z() + cd.cy, v)) {
          r_[i] = v[0] - tmpl_[i];
          ex_[i] = 0.5 * (v[1] + tgx_[i]);  // average of both frames' gradients (ESM)
          ey_[i] = 0.5 * (v[2] + tgy_[i]);
          w_[i] = 1.0;
        } else {
          r_[i] = ex_[i] = ey_[i] = 0.0;
          w_[i] = 0.0;
        }
      }
      VecX valid = w_.head(n);
      if (loss.k < 0) {
        const double sigma = robust_sigma(r_, n, w_);
        loss.k = s_.robust_scale * std::max(sigma, s_.robust_floor);
        // The first iteration's weights use the scale before the floor (the floor only sets the
        // loss the steps are judged by); as it has always been, so the figures stay comparable.
        Tukey{s_.robust_scale * sigma}.reweigh(r_, n, w_);
      } else {
        loss.reweigh(r_, n, w_);
      }
      double cost = loss.total_cost(r_, n, valid);
      if (with_dets) {
        if (det_unit < 0) det_unit = mean_strength(ex_, ey_, w_, n);
        Hd = MatX::Zero(nv, nv);
        gd = VecX::Zero(nv);
        cost += add_detection_rows(model_, data_cur_, cd, Id.scale, *detections, det_source, frame_dst, s_, det_unit,
                                   Hd, gd);
      }
      if (cost > cost_best && it > 0 && !constrained) {
        // Step rejected: back to the best pose, more damping, re-solve the stored system.
        cur = best;
        lambda *= 6;
        if (it == iters) break;
        MatX Hl = H_best;
        Hl.diagonal() += lambda * H_best.diagonal() + VecX::Constant(nv, 1e-9);
        const VecX d = Hl.ldlt().solve(g_best);
        cur = integrate(model_, best, d);
        clamp_to_limits(model_, cur);
        continue;
      }
      best = cur;
      cost_best = cost;
      lambda = std::max(lambda / 3, 1e-7);
      {
        double sw = 0, swr = 0;
        int inl = 0;
        for (int i = 0; i < n; ++i) {
          sw += w_[i];
          swr += w_[i] * r_[i] * r_[i];
          inl += w_[i] > 0.1;
        }
        out.residual = sw > 0 ? std::sqrt(swr / sw) : 1.0;
        out.points = inl;
        out.confidence = (double(inl) / n) * std::min(1.0, inl / 100.0) / (1.0 + std::pow(out.residual / 0.05, 2));
      }
      if (it == iters) break;  // final evaluation only
      auto A = A_.topRows(n);
      gradient_rows(cd, model_, data_cur_, seg_.head(n), pw_.topRows(n), ex_.head(n), ey_.head(n), A);
      H.noalias() = A.transpose() * w_.head(n).asDiagonal() * A;
      g.noalias() = -(A.transpose() * (w_.head(n).cwiseProduct(r_.head(n))));
      if (L == finest) out.H = H;
      const double mean_diag = std::max(H.trace() / nv, 1e-9);
      double mean_wg2 = 0, sw = 0;
      for (int i = 0; i < n; ++i) {
        mean_wg2 += w_[i] * (ex_[i] * ex_[i] + ey_[i] * ey_[i]);
        sw += w_[i];
      }
      mean_wg2 = sw > 0 ? mean_wg2 / sw : 0.0;
      // Prior toward the predicted velocity: damps directions the image cannot see.
      const VecX dcur = difference(model_, pose_src, cur);
      const double wp = s_.prior_weight * mean_diag;
      H.diagonal().array() += wp;
      g -= wp * (dcur - v_pred);
      // 2D joint tracks at the destination frame.
      for (const JointTrack2D& tr : tracks) {
        auto f = tr.pixels.find(frame_dst);
        if (f == tr.pixels.end()) continue;
        const Vec3 pw = data_cur_.world_from_segment[tr.segment] * tr.p_segment;
        const Vec3 pc = cd.cam_from_world * pw;
        if (pc.z() <= 1e-3) continue;
        point_jacobian(model_, data_cur_, tr.segment, pw, J3);
        const Eigen::Matrix<double, 2, Eigen::Dynamic> P = pixel_jacobian(cd, pw, J3);
        const Eigen::Vector2d uv(cd.f * pc.x() / pc.z() + cd.cx, cd.f * pc.y() / pc.z() + cd.cy);
        const Eigen::Vector2d e = f->second * Id.scale - uv;
        const double sig = s_.joint_track_sigma * Id.scale;
        // One observation with sigma 1 px counts as joint_track_weight points of mean |g|^2.
        const double wj = s_.joint_track_weight * tr.weight * mean_wg2 / (sig * sig);
        H.noalias() += wj * P.transpose() * P;
        g.noalias() += wj * P.transpose() * e;
      }
      if (with_dets) H += Hd, g += gd;
      // Scene constraints on the destination pose.
      constraint_rows(model_, data_cur_, cons, frame_dst, dir, &data_src_, prev ? &data_prev_ : nullptr, rows);
      int hard = 0;
      for (const ConstraintRow& row : rows) {
        if (row.weight > 0) {
          const double wc = row.weight * mean_diag * nv / std::max(row.d.squaredNorm(), 1e-12);
          H.noalias() += wc * row.d.transpose() * row.d;
          g.noalias() += wc * row.d.transpose() * row.e;
        } else {
          ++hard;
        }
      }
      H_best = H;
      g_best = g;
      MatX Hl = H;
      Hl.diagonal() += lambda * H.diagonal() + VecX::Constant(nv, 1e-9 * mean_diag);
      VecX d;
      if (hard > 0) {
        MatX D(hard, nv);
        VecX e(hard);
        int k = 0;
        for (const ConstraintRow& row : rows)
          if (row.weight <= 0) {
            D.row(k) = row.d;
            e[k] = row.e;
            ++k;
          }
        d = solve_equality_constrained(Hl, g, D, e);
        constrained = true;
      } else {
        d = Hl.ldlt().solve(g);
      }
      if (!d.allFinite()) break;
      cur = integrate(model_, cur, d);
      clamp_to_limits(model_, cur);
      if (d.norm() < 1e-7) {
        it = iters - 1;  // converged: one last evaluation
      }
    }
    if (!constrained) cur = best;
  }
  out.pose = cur;
  out.qdot = difference(model_, pose_src, cur);
  return out;
}

}  // namespace reenact

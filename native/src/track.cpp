#include "reenact/track.hpp"

#include "reenact/keyframe.hpp"

#include <Eigen/Cholesky>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

namespace reenact {

const char* status_name(TrackStatus s) {
  switch (s) {
    case TrackStatus::Ok: return "ok";
    case TrackStatus::Cancelled: return "cancelled";
    case TrackStatus::Diverged: return "diverged";
    case TrackStatus::Failed: return "failed";
  }
  return "?";
}

// ---------------------------------------------------------------------------------------------
// Visible sample points

PointSampler::PointSampler(const Model& model, const TrackSettings& settings) : s_(settings), raster_(model, 16) {
  options_.drop_silhouette = true;
  options_.grazing_cos = settings.min_facing;
}

const std::vector<VisiblePoint>& PointSampler::sample(const Model& model, const Data& data, const Camera& camera) {
  sample_surface(model, data, camera, s_.points_per_pixel, samples_);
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

Camera level_camera(const Camera& camera, double scale) {
  Camera c = camera;
  c.f *= scale;
  c.cx *= scale;
  c.cy *= scale;
  c.width = std::max(1, int(std::lround(camera.width * scale)));
  c.height = std::max(1, int(std::lround(camera.height * scale)));
  return c;
}

double robust_weights(const VecX& r, int n, double c, VecX& w) {
  thread_local std::vector<double> a;
  a.clear();
  for (int i = 0; i < n; ++i)
    if (w[i] > 0) a.push_back(std::abs(r[i]));
  if (a.empty()) return 0.0;
  std::nth_element(a.begin(), a.begin() + a.size() / 2, a.end());
  const double sigma = std::max(1.4826 * a[a.size() / 2], 2e-3);
  const double k = c * sigma;
  for (int i = 0; i < n; ++i) {
    if (w[i] <= 0) continue;
    const double u = r[i] / k;
    w[i] = std::abs(u) < 1 ? (1 - u * u) * (1 - u * u) : 0.0;
  }
  return sigma;
}

// ---------------------------------------------------------------------------------------------
// Per-frame estimate

FrameTracker::FrameTracker(const Model& model, const TrackSettings& settings)
    : model_(model), s_(settings), sampler_(model, settings), data_src_(model), data_cur_(model),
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

// Tukey rho at fixed scale k: the robust cost compared across LM steps.
double tukey_cost(const VecX& r, const VecX& valid, int n, double k) {
  double c = 0;
  const double k2 = k * k / 6.0;
  for (int i = 0; i < n; ++i) {
    if (valid[i] <= 0) {
      c += k2;  // a point that left the image costs as much as an outlier
      continue;
    }
    const double u = r[i] / k;
    c += std::abs(u) < 1 ? k2 * (1 - std::pow(1 - u * u, 3)) : k2;
  }
  return c;
}

}  // namespace

FrameEstimate FrameTracker::estimate(const FramePyramid& src, const FramePyramid& dst, const Camera& cam_src,
                                     const Camera& cam_dst, const Pose& pose_src, int frame_src, int frame_dst,
                                     const Pose* prev, const std::vector<SceneConstraint>& cons,
                                     const std::vector<JointTrack2D>& tracks) {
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
    double k_tukey = -1, cost_best = std::numeric_limits<double>::infinity();
    // With hard scene constraints each step is a projected (KKT) step; the photometric cost alone
    // cannot judge it, so no step is rejected and the last iterate is kept.
    bool constrained = false;
    Pose best = cur;
    VecX delta_best;
    MatX H_best;
    VecX g_best;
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
      if (k_tukey < 0) k_tukey = s_.robust_scale * std::max(robust_weights(r_, n, s_.robust_scale, w_), s_.robust_floor);
      else {
        for (int i = 0; i < n; ++i) {
          if (w_[i] <= 0) continue;
          const double u = r_[i] / k_tukey;
          w_[i] = std::abs(u) < 1 ? (1 - u * u) * (1 - u * u) : 0.0;
        }
      }
      const double cost = tukey_cost(r_, valid, n, k_tukey);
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

// ---------------------------------------------------------------------------------------------
// Whole-clip tracking

void validate(const TrackInput& in, const TrackSettings& s) {
  if (!in.model || in.model->size() == 0) throw std::invalid_argument("track: model is empty");
  if (!in.clip) throw std::invalid_argument("track: clip is missing");
  if (in.cameras.empty()) throw std::invalid_argument("track: cameras is empty (give one, or one per frame)");
  if (in.cameras.size() != 1 && int(in.cameras.size()) < in.clip->frame_count())
    throw std::invalid_argument("track: cameras has " + std::to_string(in.cameras.size()) +
                                " entries; give one (static) or one per clip frame (" +
                                std::to_string(in.clip->frame_count()) + ")");
  for (const Camera& c : in.cameras) c.validate();
  if (in.keyframes.empty()) throw std::invalid_argument("track: keyframes is empty (need a pose at one frame at least)");
  for (const auto& kv : in.keyframes) {
    if (kv.first < 0 || kv.first >= in.clip->frame_count())
      throw std::invalid_argument("track: keyframe at frame " + std::to_string(kv.first) + " is outside the clip (0.." +
                                  std::to_string(in.clip->frame_count() - 1) + ")");
    if (kv.second.rotations.size() != in.model->size())
      throw std::invalid_argument("track: keyframe at frame " + std::to_string(kv.first) + " has " +
                                  std::to_string(kv.second.rotations.size()) + " rotations, model has " +
                                  std::to_string(in.model->size()) + " segments");
    bool finite = kv.second.root_translation.allFinite();
    for (const Quat& q : kv.second.rotations) finite = finite && q.coeffs().allFinite() && q.norm() > 0.5;
    if (!finite) throw std::invalid_argument("track: keyframe at frame " + std::to_string(kv.first) + " is not finite");
  }
  for (const auto& kv : in.keyframes)
    if (landmarks_in_view(*in.model, kv.second, in.camera(kv.first)) == 0)
      throw std::invalid_argument("track: at keyframe frame " + std::to_string(kv.first) +
                                  " the body is outside the camera view (no joint projects into the image)");
  for (const SceneConstraint& c : in.scene_constraints) validate(c, *in.model);
  for (const JointTrack2D& t : in.joint_tracks)
    if (t.segment < 0 || t.segment >= int(in.model->size()))
      throw std::invalid_argument("track: joint track on segment " + std::to_string(t.segment) + " not in the model");
  if (s.pyramid_levels < 1 || s.iterations < 1 || s.max_points < 8)
    throw std::invalid_argument("track: settings need pyramid_levels >= 1, iterations >= 1, max_points >= 8");
  if (s.raster_width < 16) throw std::invalid_argument("track: settings need raster_width >= 16 (the visibility z-buffer)");
  if (in.silhouette) {
    if (in.silhouette->plate().empty())
      throw std::invalid_argument("track: the silhouette clip must be opened in foreground mode");
    if (in.silhouette->width() != in.clip->width() || in.silhouette->height() != in.clip->height() ||
        in.silhouette->frame_count() < in.clip->frame_count())
      throw std::invalid_argument("track: the silhouette clip must match the clip (same file, crop and scale)");
    if (!(s.silhouette_weight >= 0) || s.silhouette_points < 8)
      throw std::invalid_argument("track: settings need silhouette_weight >= 0 and silhouette_points >= 8");
  }
  if (s.full_iterations < 0 || s.full_coarse_levels < 0 || s.full_level < 0 || s.init_level < 0)
    throw std::invalid_argument("track: settings need full_iterations, full_coarse_levels, full_level, init_level >= 0");
  if (!(s.points_per_pixel > 0) || !(s.smoothness >= 0) || !(s.anchor_weight >= 0) || !(s.robust_scale > 0))
    throw std::invalid_argument("track: settings need points_per_pixel > 0, robust_scale > 0, smoothness and "
                                "anchor_weight >= 0");
}

TrackResult track(const TrackInput& in, const TrackSettings& settings, const ProgressFn& progress) {
  validate(in, settings);
  const Model& model = *in.model;
  Clip& clip = *in.clip;
  const int kfirst = in.keyframes.begin()->first, klast = in.keyframes.rbegin()->first;
  int first = in.first_frame >= 0 ? in.first_frame : kfirst;
  int last = in.last_frame >= 0 ? in.last_frame : (in.keyframes.size() > 1 ? klast : clip.frame_count() - 1);
  if (first > last) std::swap(first, last);
  if (last >= clip.frame_count())
    throw std::out_of_range(clip.path() + ": frame " + std::to_string(last) + " is past the end (clip has " +
                            std::to_string(clip.frame_count()) + " frames)");
  const int F = last - first + 1;
  TrackResult res;
  res.first_frame = first;
  res.poses.assign(F, Pose::rest(model));
  res.solved.assign(F, 0);
  res.residual = VecX::Constant(F, std::numeric_limits<double>::quiet_NaN());
  res.confidence = res.residual;
  res.points = Eigen::VectorXi::Zero(F);

  // Keyframes inside the range; the interval solve needs all its frames in the cache.
  std::vector<int> keys;
  for (const auto& kv : in.keyframes)
    if (kv.first >= first && kv.first <= last) keys.push_back(kv.first);
  int longest = 2;
  for (std::size_t i = 1; i < keys.size(); ++i) longest = std::max(longest, keys[i] - keys[i - 1] + 1);
  clip.reserve(std::size_t(longest) + 3);
  if (in.silhouette) in.silhouette->reserve(std::size_t(longest) + 3);

  FrameTracker tracker(model, settings);
  bool cancelled = false;
  std::vector<double> history;
  auto poll = [&](int frame, double residual) {
    if (cancelled) return false;
    if (progress && !progress(frame, residual)) cancelled = true;
    return !cancelled;
  };
  auto store = [&](const Stretch& st) {
    for (std::size_t i = 0; i < st.poses.size(); ++i) {
      const int f = st.first + int(i) - first;
      if (f < 0 || f >= F) continue;
      res.poses[f] = st.poses[i];
      res.solved[f] = 1;
      res.residual[f] = st.residual[i];
      res.confidence[f] = st.confidence[i];
      res.points[f] = st.points[i];
    }
    if (!st.warning.empty()) res.warnings.push_back(st.warning);
    if (!st.error.empty() && res.error.empty()) {
      res.error = st.error;
      res.status = st.read_error ? TrackStatus::Failed : TrackStatus::Diverged;
    }
    if (st.cancelled) cancelled = true;
  };
  auto key_stretch = [&](int f) {
    Stretch st;
    st.first = f;
    st.poses = {in.keyframes.at(f)};
    st.residual = {0.0};
    st.confidence = {1.0};
    st.points = {0};
    return st;
  };

  if (keys.empty()) {
    // The range holds no keyframe: start from the nearest one before (or after) it.
    auto it = in.keyframes.upper_bound(first);
    const bool before = it != in.keyframes.begin();
    const int k = before ? std::prev(it)->first : in.keyframes.begin()->first;
    Stretch st = before ? track_sequence(in, settings, tracker, k, last, in.keyframes.at(k), nullptr, poll)
                        : track_sequence(in, settings, tracker, k, first, in.keyframes.at(k), nullptr, poll);
    store(st);
  } else {
    // Before the first keyframe: backward tracking.
    if (keys.front() > first) {
      store(key_stretch(keys.front()));
      store(track_sequence(in, settings, tracker, keys.front(), first, in.keyframes.at(keys.front()), nullptr, poll));
    }
    for (std::size_t i = 0; i + 1 < keys.size() && !cancelled; ++i) {
      const int a = keys[i], b = keys[i + 1];
      const Pose* before = (a - 1 >= first && res.solved[a - 1 - first]) ? &res.poses[a - 1 - first] : nullptr;
      Pose before_copy;
      if (before) before_copy = *before;
      Stretch st = settings.mode == KeyframeMode::Full
                       ? solve_interval_full(in, settings, tracker, a, b, in.keyframes.at(a), in.keyframes.at(b),
                                             before ? &before_copy : nullptr, poll)
                       : solve_interval_paper(in, settings, tracker, a, b, in.keyframes.at(a), in.keyframes.at(b),
                                              before ? &before_copy : nullptr, poll);
      store(st);
    }
    if (!cancelled) {
      const int k = keys.back();
      store(key_stretch(k));
      if (k < last) {
        const Pose* before = (k - 1 >= first && res.solved[k - 1 - first]) ? &res.poses[k - 1 - first] : nullptr;
        Pose before_copy;
        if (before) before_copy = *before;
        store(track_sequence(in, settings, tracker, k, last, in.keyframes.at(k), before ? &before_copy : nullptr,
                             poll));
      }
    }
  }
  // Keyframes are exact in the result.
  for (int k : keys) {
    res.poses[k - first] = in.keyframes.at(k);
    if (!res.solved[k - first]) {
      res.solved[k - first] = 1;
      res.residual[k - first] = 0.0;
      res.confidence[k - first] = 1.0;
    }
  }
  res.frames_done = int(std::count(res.solved.begin(), res.solved.end(), 1));
  if (cancelled && res.status == TrackStatus::Ok) res.status = TrackStatus::Cancelled;
  return res;
}

// ---------------------------------------------------------------------------------------------
// Sequential tracking (forward or backward) with divergence detection

namespace {

// Per segment: how far (m) its joint reaches at rest, to the farthest solid tip or landmark of
// the segment and its descendants. A turn of w rad moves that point about reach * w.
std::vector<double> segment_reach(const Model& model) {
  Data d(model);
  forward_kinematics(model, d, Pose::rest(model));
  const int n = int(model.size());
  std::vector<double> reach(n, 0.0);
  auto spread = [&](int seg, const Vec3& p_world) {
    for (int k = seg; k >= 0; k = model.segments[k].parent)
      reach[k] = std::max(reach[k], (p_world - d.world_from_segment[k].translation()).norm());
  };
  for (int k = 0; k < n; ++k)
    spread(k, d.world_from_segment[k] * Vec3(0, model.segments[k].solid.length, 0));
  for (const Landmark& l : model.landmarks) spread(l.segment, d.world_from_segment[l.segment] * l.p_segment);
  return reach;
}

}  // namespace

Stretch track_sequence(const TrackInput& in, const TrackSettings& s, FrameTracker& tracker, int from, int to,
                       const Pose& pose_from, const Pose* before, const ProgressFn& poll) {
  const Model& model = *in.model;
  const std::vector<double> reach = segment_reach(model);
  Clip& clip = *in.clip;
  const int dir = to >= from ? 1 : -1;
  std::vector<Pose> poses{pose_from};
  std::vector<double> resid{0.0}, conf{1.0};
  std::vector<int> pts{0};
  std::vector<MatX> Hs{MatX::Zero(model.nv, model.nv)};
  std::vector<VecX> qd{VecX::Zero(model.nv)};
  Stretch st;
  std::vector<double> seen;
  Pose prev_pose;
  bool have_prev = before != nullptr;
  if (have_prev) prev_pose = *before;
  for (int f = from; f != to; f += dir) {
    const int g = f + dir;
    FrameEstimate est;
    try {
      auto src = clip.frame(f);
      auto dst = clip.frame(g);
      est = tracker.estimate(*src, *dst, in.camera(f), in.camera(g), poses.back(), f, g,
                             have_prev ? &prev_pose : nullptr, in.scene_constraints, in.joint_tracks);
    } catch (const std::exception& e) {
      st.failed_frame = g;
      st.error = e.what();
      st.read_error = true;
      break;
    }
    // Divergence: NaN, residual explosion, a jump no body makes in one frame.
    std::string why;
    bool finite = est.pose.root_translation.allFinite() && est.qdot.allFinite() && std::isfinite(est.residual);
    if (!finite) why = "the pose became NaN";
    // Checked before the residual: an empty image explains the residual.
    if (why.empty() && landmarks_in_view(model, est.pose, in.camera(g)) == 0) why = "the body left the camera view";
    if (why.empty() && !seen.empty()) {
      std::vector<double> tmp = seen;
      std::nth_element(tmp.begin(), tmp.begin() + tmp.size() / 2, tmp.end());
      const double med = tmp[tmp.size() / 2];
      if (est.residual > 0.08 && est.residual > s.divergence_factor * std::max(med, 0.01))
        why = "the image residual exploded (" + std::to_string(est.residual) + ", median " + std::to_string(med) + ")";
    }
    if (why.empty()) {
      // A joint turn counts as impossible only when it moves some point of the body more than
      // max_root_step: a small, poorly observed segment (a hand at a fast punch, a foot) can flip
      // while the rest of the body tracks well. Such a segment is held at the previous frame's
      // rotation instead of ending the interval (the keyframe refinement and the next frames
      // re-fit it); a big segment's impossible turn is still divergence.
      std::vector<int> held;
      for (std::size_t k = 0; k < model.size() && why.empty(); ++k) {
        const Segment& seg = model.segments[k];
        if (seg.joint == JointType::Root) {
          if (est.qdot.segment<3>(seg.idx_v).norm() > s.max_root_step) why = "the root moved too far in one frame";
          else if (est.qdot.segment<3>(seg.idx_v + 3).norm() > s.max_joint_step) why = "the root turned too far in one frame";
          continue;
        }
        const double step = est.qdot.segment(seg.idx_v, seg.nv).norm();
        if (step <= s.max_joint_step) continue;
        if (step * reach[k] > s.max_root_step) why = "segment '" + seg.name + "' turned too far in one frame";
        else held.push_back(int(k));
      }
      if (why.empty()) {
        for (int k : held) {
          const Segment& seg = model.segments[k];
          est.pose.rotations[k] = poses.back().rotations[k];
          est.qdot.segment(seg.idx_v, seg.nv).setZero();
        }
        if (!held.empty()) est.confidence *= 0.5;  // a part of the body was not followed here
      }
    }
    if (!why.empty()) {
      st.failed_frame = g;
      st.error = "tracking diverged at frame " + std::to_string(g) + ": " + why;
      break;
    }
    seen.push_back(est.residual);
    prev_pose = poses.back();
    have_prev = true;
    poses.push_back(est.pose);
    resid.push_back(est.residual);
    conf.push_back(est.confidence);
    pts.push_back(est.points);
    Hs.push_back(std::move(est.H));
    qd.push_back(std::move(est.qdot));
    if (poll && !poll(g, est.residual)) {
      st.cancelled = true;
      break;
    }
  }
  if (dir < 0) {
    std::reverse(poses.begin(), poses.end());
    std::reverse(resid.begin(), resid.end());
    std::reverse(conf.begin(), conf.end());
    std::reverse(pts.begin(), pts.end());
    std::reverse(Hs.begin(), Hs.end());
    std::reverse(qd.begin(), qd.end());
  }
  st.first = dir > 0 ? from : from - int(poses.size()) + 1;
  st.poses = std::move(poses);
  st.residual = std::move(resid);
  st.confidence = std::move(conf);
  st.points = std::move(pts);
  st.H = std::move(Hs);
  st.qdot = std::move(qd);
  return st;
}

}  // namespace reenact

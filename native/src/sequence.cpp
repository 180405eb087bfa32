#include "reenact/sequence.hpp"

#include <algorithm>
#include <cmath>

namespace reenact {

Stretch keyframe_stretch(int frame, const Pose& pose) {
  Stretch st;
  st.first = frame;
  st.poses = {pose};
  st.residual = {0.0};
  st.confidence = {1.0};
  st.points = {0};
  return st;
}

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

// Why the estimate `est` at a frame seen by `camera` is not a tracked frame; empty when it is.
// `residuals`: those of the frames tracked so far; `previous`: the pose the estimate started
// from. A small segment's impossible turn is not divergence: it is held at `previous` in `est`.
std::string divergence(const Model& model, const TrackSettings& s, const std::vector<double>& reach,
                       const Camera& camera, const std::vector<double>& residuals, const Pose& previous,
                       FrameEstimate& est) {
  const bool finite = est.pose.root_translation.allFinite() && est.qdot.allFinite() && std::isfinite(est.residual);
  if (!finite) return "the pose became NaN";
  // Checked before the residual: an empty image explains the residual.
  if (landmarks_in_view(model, est.pose, camera) == 0) return "the body left the camera view";
  if (!residuals.empty()) {
    std::vector<double> tmp = residuals;
    std::nth_element(tmp.begin(), tmp.begin() + tmp.size() / 2, tmp.end());
    const double med = tmp[tmp.size() / 2];
    if (est.residual > 0.08 && est.residual > s.divergence_factor * std::max(med, 0.01))
      return "the image residual exploded (" + std::to_string(est.residual) + ", median " + std::to_string(med) + ")";
  }
  // A joint turn counts as impossible only when it moves some point of the body more than
  // max_root_step: a small, poorly observed segment (a hand at a fast punch, a foot) can flip
  // while the rest of the body tracks well. Such a segment is held at the previous frame's
  // rotation instead of ending the interval (the keyframe refinement and the next frames
  // re-fit it); a big segment's impossible turn is still divergence.
  std::vector<int> held;
  for (std::size_t k = 0; k < model.size(); ++k) {
    const Segment& seg = model.segments[k];
    if (seg.joint == JointType::Root) {
      if (est.qdot.segment<3>(seg.idx_v).norm() > s.max_root_step) return "the root moved too far in one frame";
      if (est.qdot.segment<3>(seg.idx_v + 3).norm() > s.max_joint_step) return "the root turned too far in one frame";
      continue;
    }
    const double step = est.qdot.segment(seg.idx_v, seg.nv).norm();
    if (step <= s.max_joint_step) continue;
    if (step * reach[k] > s.max_root_step) return "segment '" + seg.name + "' turned too far in one frame";
    held.push_back(int(k));
  }
  for (int k : held) {
    const Segment& seg = model.segments[k];
    est.pose.rotations[k] = previous.rotations[k];
    est.qdot.segment(seg.idx_v, seg.nv).setZero();
  }
  if (!held.empty()) est.confidence *= 0.5;  // a part of the body was not followed here
  return "";
}

}  // namespace

VecX keyframe_velocity(const Model& model, const Pose& Ka, const Pose& Kb, int a, int b) {
  VecX v = VecX::Zero(model.nv);
  if (a == b) return v;
  for (const Segment& seg : model.segments)
    if (seg.joint == JointType::Root)
      v.segment<3>(seg.idx_v) = (Kb.root_translation - Ka.root_translation) / double(b - a);
  return v;
}

Stretch track_sequence(const TrackInput& in, const TrackSettings& s, FrameTracker& tracker, int from, int to,
                       const Pose& pose_from, const Pose* before, const ProgressFn& poll, const VecX* velocity) {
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
  VecX step;  // the first frame's guess, in this pass's direction
  if (velocity) step = double(to >= from ? 1 : -1) * *velocity;
  for (int f = from; f != to; f += dir) {
    const int g = f + dir;
    FrameEstimate est;
    try {
      auto src = clip.frame(f);
      auto dst = clip.frame(g);
      est = tracker.estimate(*src, *dst, in.camera(f), in.camera(g), poses.back(), f, g,
                             have_prev ? &prev_pose : nullptr, in.scene_constraints, in.joint_tracks,
                             &in.detections, velocity && !have_prev ? &step : nullptr);
    } catch (const std::exception& e) {
      st.failed_frame = g;
      st.error = e.what();
      st.read_error = true;
      break;
    }
    std::string why = divergence(model, s, reach, in.camera(g), seen, poses.back(), est);
    bool fitted = false;
    if (s.detection_start && !in.detections.empty()) {
      // Fusion: a frame that diverged, or that ended far from the detections, takes its pose
      // fitted to them (from the previous frame's), and tracking goes on from there.
      const double e = why.empty() ? detection_error_px(model, in.camera(g), est.pose, in.detections, g, s) : -1;
      if (!why.empty() || e >= 0) {
        const DetectionFit fit = fit_to_detections(model, in.camera(g), poses.back(), in.detections, g, s);
        if (fit.ok && (why.empty() ? fit.error_px + s.detection_fallback_px < e
                                   : fit.error_px <= 2 * s.detection_fallback_px + kDetectionTukey * s.detection_sigma)) {
          if (st.warning.empty())
            st.warning = (why.empty() ? "frame " + std::to_string(g) + " ended far from the detections"
                                      : "tracking diverged at frame " + std::to_string(g) + ": " + why) +
                         "; the pose was fitted to the detections there and tracking went on";
          est.qdot = difference(model, poses.back(), fit.pose);
          est.pose = fit.pose;
          est.confidence *= 0.5;
          why.clear();
          fitted = true;
        }
      }
    }
    if (!why.empty()) {
      st.failed_frame = g;
      st.error = "tracking diverged at frame " + std::to_string(g) + ": " + why;
      break;
    }
    if (!fitted) seen.push_back(est.residual);  // a fitted frame's image residual is no reference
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

// The per-frame estimate of seed §2.2 (layer "frame tracker"): the pose at one frame from the pose
// at its neighbour, by the spatio-temporal gradient rows G^T J qdot = -E_t (eq. 8) over the
// visible sample points, iterated coarse to fine as Gauss-Newton with warping, Tukey weights
// (robust_loss.hpp), damping toward the predicted velocity, joint limits, scene constraints
// (eq. 14; hard ones by the KKT solve) and 2D joint tracks as soft terms.
#pragma once

#include "reenact/detections.hpp"
#include "reenact/robust_loss.hpp"
#include "reenact/track_input.hpp"

namespace reenact {

// Per-frame estimate: pose at frame `dst` from the pose at frame `src` (dst = src +- 1).
struct FrameEstimate {
  Pose pose;
  double residual = 0.0;   // robust RMS intensity residual at the finest level
  int points = 0;          // inlier points at the finest level
  double confidence = 0.0; // 0..1
  MatX H;                  // final J^T W J at the finest level (paper mode)
  VecX qdot;               // difference(src pose, result)
};

class FrameTracker {
 public:
  FrameTracker(const Model& model, const TrackSettings& settings);
  // `prev` / `prev2`: poses at src - dir and src - 2 dir when known (velocity prior, scene
  // constraints on velocity/acceleration); `tracks`: 2D joint tracks (markers); `detections`: a
  // keypoint network's joints (detections.hpp; labels decided on the iterate before each level).
  FrameEstimate estimate(const FramePyramid& src, const FramePyramid& dst, const Camera& cam_src,
                         const Camera& cam_dst, const Pose& pose_src, int frame_src, int frame_dst,
                         const Pose* prev, const std::vector<SceneConstraint>& cons,
                         const std::vector<JointTrack2D>& tracks,
                         const std::vector<JointTrack2D>* detections = nullptr);
  PointSampler& sampler() { return sampler_; }
  // Cheaper passes (the full mode's starting tracks): stop at `finest_level`, `iterations` each.
  void set_pass(int finest_level, int iterations) { finest_ = finest_level, iters_ = iterations; }

 private:
  const Model& model_;
  TrackSettings s_;
  PointSampler sampler_;
  int finest_ = 0, iters_ = 0;
  Data data_src_, data_cur_, data_prev_, data_tmp_;
  // scratch, reused across frames: no per-point heap allocations in the loops
  Eigen::VectorXi seg_;
  Points3 pw_;
  VecX tmpl_, tgx_, tgy_, ex_, ey_, r_, w_;
  MatX A_;
};

}  // namespace reenact

// The tracker of seed §2.2/§3: spatio-temporal gradient rows G^T J qdot = -E_t (eq. 8) from
// visible sample points, iterated as coarse-to-fine Gauss-Newton with warping, robust weights,
// damping toward the previous velocity, joint limits; keyframe constraints (paper's eq. 13, or
// the full interval solve), scene constraints (eq. 14) and 2D joint tracks as soft terms.
#pragma once

#include "reenact/body.hpp"
#include "reenact/camera.hpp"
#include "reenact/frames.hpp"
#include "reenact/scene_constraints.hpp"
#include "reenact/visibility.hpp"

#include <functional>
#include <map>
#include <string>
#include <vector>

namespace reenact {

enum class KeyframeMode { Full, Paper };
// Where the full interval solve starts: frame-to-frame tracking from both keyframes (blended;
// the keyframes' interpolation stands in where a pass diverged), or the interpolation alone
// (low frame rates: steps between frames too big for frame-to-frame tracking to hold on), or
// both, keeping per interval the solve whose frames agree better with the images (Auto; twice
// the work).
enum class IntervalStart { Track, Interpolate, Auto };

struct TrackSettings {
  KeyframeMode mode = KeyframeMode::Full;
  int pyramid_levels = 4;       // coarse-to-fine levels used (<= the clip's pyramid)
  int iterations = 4;           // Gauss-Newton iterations per level (per-frame estimate)
  int max_points = 1200;        // visible sample points used per frame (at the finest level)
  double points_per_pixel = 0.05;  // surface samples per pixel of projected area (before culling)
  int raster_width = 320;       // the visibility z-buffer is rendered at most this wide
  double min_gradient = 0.004;  // |grad E| per level-0 pixel below which a point is dropped
  double min_facing = 0.25;     // cos(normal, view) below which a point is too near the silhouette
  double robust_scale = 4.685;  // Tukey biweight constant, in MAD-sigmas
  double robust_floor = 0.02;   // lower bound of that sigma (intensity, [0, 1]): a part moving
                                // faster than the rest must not be rejected as an outlier
  double prior_weight = 1e-3;   // pull toward the predicted velocity (x mean diag of J^T W J)
  double damping = 1e-4;        // Levenberg-Marquardt start (x diag)
  double velocity_decay = 0.9;  // predicted velocity = decay * previous velocity
  // Full keyframe mode
  int full_iterations = 4;      // Gauss-Newton iterations over each interval
  int full_level = 0;           // finest level of the interval solve (coarser first)
  int full_coarse_levels = 1;   // ...starting this many levels coarser, one iteration each
  IntervalStart interval_start = IntervalStart::Track;
  int init_level = 0;           // its forward/backward starting passes stop at this level...
  int init_iterations = 3;      // ...with this many iterations per level
  double smoothness = 2e-3;     // acceleration prior (x mean diag), keeps unobservable DOF calm
  double anchor_weight = 0.5;   // each frame also compared with the keyframes' own images
                                // (no accumulated drift), per point, fading with distance
  double keyframe_weight = 0.0; // 0: keyframes hard (exact); > 0: weighted (x mean diag)
  // Paper keyframe mode: lambda of eq. 13 (x mean diag of the per-frame normal matrices)
  double paper_lambda = 1e3;
  double silhouette_weight = 1.0;  // one outline point ~ this many photometric points of mean
                                   // strength (when TrackInput::silhouette is given)
  int silhouette_points = 400;     // outline points per frame
  double joint_track_weight = 20.0;  // one 2D joint observation ~ this many sample points
  double joint_track_sigma = 2.0;    // pixels
  // Divergence: residual above this multiple of the running median (and above 0.08), a root
  // step above max_root_step metres or a joint step above max_joint_step radians per frame that
  // moves some point of the body (its reach at rest x the angle) more than max_root_step. A
  // smaller segment over max_joint_step (a hand) is held at the previous frame's rotation.
  double divergence_factor = 6.0;
  double max_root_step = 0.5;
  double max_joint_step = 1.5;
};

// 2D positions of a model landmark over frames (markers from the Clip Editor), soft terms.
struct JointTrack2D {
  int segment = 0;
  Vec3 p_segment = Vec3::Zero();
  std::map<int, Eigen::Vector2d> pixels;  // frame -> level-0 pixel (x right, y down)
  double weight = 1.0;                    // multiplies settings.joint_track_weight
};

struct TrackInput {
  const Model* model = nullptr;
  Clip* clip = nullptr;
  std::vector<Camera> cameras;          // one (static) or one per clip frame (moving camera)
  std::map<int, Pose> keyframes;        // clip frame -> pose; at least one
  std::vector<SceneConstraint> scene_constraints;
  std::vector<JointTrack2D> joint_tracks;
  // Optional: the same clip in foreground mode (ClipOptions::foreground: a static camera, same
  // crop and scale). The full keyframe solve then also pulls the model's outline onto the
  // outline of what stands in front of the clean plate (silhouette_weight): a dark, untextured
  // actor gives the brightness-constancy rows little more than that outline.
  Clip* silhouette = nullptr;
  int first_frame = -1, last_frame = -1;  // -1: first keyframe / last keyframe (or clip end
                                           // when only one keyframe)
  const Camera& camera(int frame) const {
    return cameras.size() == 1 ? cameras[0] : cameras.at(static_cast<std::size_t>(frame));
  }
};

enum class TrackStatus { Ok, Cancelled, Diverged, Failed };
const char* status_name(TrackStatus s);

struct TrackResult {
  int first_frame = 0;
  std::vector<Pose> poses;         // one per frame of [first_frame, last frame]
  std::vector<char> solved;        // 1 where poses[i] holds a result
  VecX residual, confidence;       // per frame (NaN where not solved); residual: robust RMS
  Eigen::VectorXi points;          // sample points used per frame
  int frames_done = 0;
  TrackStatus status = TrackStatus::Ok;
  std::string error;               // names the frame for Diverged / Failed
  std::vector<std::string> warnings;  // recovered trouble (a starting pass diverged), by frame
};

// Called once per tracked frame; return false to cancel (the frames done are returned).
using ProgressFn = std::function<bool(int frame, double residual)>;

void validate(const TrackInput& in, const TrackSettings& s);
TrackResult track(const TrackInput& in, const TrackSettings& settings, const ProgressFn& progress = {});

// ---- building blocks (used by the keyframe solvers and the tests) ---------------------------

// Visible sample points of the model for one pose and camera (visibility.hpp: surface samples,
// z-buffer, silhouette test), without silhouette points, thinned evenly to at most max_points.
class PointSampler {
 public:
  PointSampler(const Model& model, const TrackSettings& settings);
  // Needs forward_kinematics on data. The result stays valid until the next call.
  const std::vector<VisiblePoint>& sample(const Model& model, const Data& data, const Camera& camera);
  // Whether a point of `segment` is seen in the z-buffer of the last sample() call.
  bool seen(const Vec3& p_world, int segment) const;
  // Surface points on the outline of the whole body's projection (z-buffer pixels next to the
  // background), evenly thinned to at most max_points: the model's silhouette. Needs
  // forward_kinematics on data. Valid until the next call; re-renders the z-buffer.
  const std::vector<VisiblePoint>& contour(const Model& model, const Data& data, const Camera& camera, int max_points);

 private:
  TrackSettings s_;
  Camera small_;
  BodyRaster raster_;
  std::vector<SurfaceSample> samples_;
  std::vector<VisiblePoint> all_, out_, contour_;
  VisibilityOptions options_;
};

// Camera of a pyramid level (f, cx, cy, size scaled).
Camera level_camera(const Camera& camera, double scale);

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
  // constraints on velocity/acceleration); `tracks`: 2D joint tracks.
  FrameEstimate estimate(const FramePyramid& src, const FramePyramid& dst, const Camera& cam_src,
                         const Camera& cam_dst, const Pose& pose_src, int frame_src, int frame_dst,
                         const Pose* prev, const std::vector<SceneConstraint>& cons,
                         const std::vector<JointTrack2D>& tracks);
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

// Robust RMS and Tukey weights of residuals r (weights in w); returns sigma used.
double robust_weights(const VecX& r, int n, double c, VecX& w);

}  // namespace reenact

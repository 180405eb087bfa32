// What the tracker is given (layer "track input", under every tracker layer): TrackSettings with
// ONE table of its fields (name, member, range, doc) that the checks and the Python conversion
// both read, the 2D joint tracks, the TrackInput bundle, and their validation.
#pragma once

#include "reenact/camera.hpp"
#include "reenact/frames.hpp"
#include "reenact/scene_constraints.hpp"
#include "reenact/visibility.hpp"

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

// The tracker's settings with their defaults. What each does and its allowed range: the table
// in track_input.cpp (setting_fields()), which is also what Python sees.
struct TrackSettings {
  KeyframeMode mode = KeyframeMode::Full;
  int pyramid_levels = 4;
  int iterations = 4;
  int max_points = 1200;
  double points_per_pixel = 0.05;
  int min_segment_points = 20;
  int raster_width = 320;
  double min_gradient = 0.004;
  double min_facing = 0.25;
  double robust_scale = 4.685;
  double robust_floor = 0.02;
  double prior_weight = 1e-3;
  double damping = 1e-4;
  double velocity_decay = 0.9;
  // full keyframe mode (the interval solve)
  int full_iterations = 4;
  int full_level = 0;
  int full_coarse_levels = 1;
  IntervalStart interval_start = IntervalStart::Track;
  int init_level = 0;
  int init_iterations = 3;
  double smoothness = 2e-3;
  double anchor_weight = 0.5;
  double keyframe_weight = 0.0;
  // off: neutral on the tuning motions at 640x480 (bench/results/tuning_*.json; README, Holdout)
  double depth_prior_weight = 0.0;
  double depth_prior_sigma = 0.05;
  // paper keyframe mode
  double paper_lambda = 1e3;
  // outline term and 2D joint tracks
  double silhouette_weight = 1.0;
  int silhouette_points = 400;
  double joint_track_weight = 20.0;
  double joint_track_sigma = 2.0;
  // 2D detections (a keypoint network): robust, confidence-weighted, left/right swaps undone
  double detection_weight = 10.0;
  double detection_sigma = 3.0;
  double detection_min_confidence = 0.2;  // chosen on the footage truth's tuning frames
                                          // (bench/results/footage_tuning.json), as are the others
  int detection_robust = 1;
  // ...corrected by their offsets at the interval's keyframes (detections.hpp); an offset above
  // this fraction of the person's height in the image is a miss at the keyframe, not a bias
  int detection_keyframe_offsets = 1;
  double detection_offset_max = 0.25;
  // ...with detections the interval solve starts from each frame's pose fitted to them (from the
  // keyframes' interpolation; no frame-to-frame passes), and a solved frame (or a tracked one
  // past the keyframes) that ends farther than detection_fallback_px from them than its fit falls
  // back to the fit, frame by frame, instead of ending the interval
  int detection_start = 1;
  double detection_fallback_px = 4.0;
  // divergence
  double divergence_factor = 6.0;
  double max_root_step = 0.5;
  double keyframe_step_factor = 3.0;
  double max_joint_step = 1.5;
};


// One row of the settings table: the name (the Python key), the member it sets, its allowed
// range and what it does. A new setting is a member above plus one row in track_input.cpp.
struct SettingField {
  enum class Kind { Int, Real, Choice };
  const char* name = "";
  Kind kind = Kind::Real;
  int TrackSettings::*int_member = nullptr;
  double TrackSettings::*real_member = nullptr;
  double lo = -1e300, hi = 1e300;  // allowed range, inclusive...
  bool lo_open = false;            // ...except lo itself when set (x > lo)
  std::vector<std::string> choices;                  // Choice: names in enum order
  int (*get_choice)(const TrackSettings&) = nullptr;  // Choice: the enum as its index
  void (*set_choice)(TrackSettings&, int) = nullptr;
  const char* doc = "";

  double get(const TrackSettings& s) const;  // Int, Real
  // Throws std::invalid_argument naming the setting when x is not finite or out of range
  // (an Int takes the integer part, as int(x) does).
  void set(TrackSettings& s, double x) const;
  // Choice by name, case-insensitive; throws naming the choices.
  void set(TrackSettings& s, const std::string& choice) const;
  std::string range_text() const;  // ">= 1", "in [0, 1]", "'full' or 'paper'"
};

// All settings, in the order of TrackSettings.
const std::vector<SettingField>& setting_fields();
// The row named `name`; throws std::invalid_argument listing the known names when there is none.
const SettingField& setting_field(const std::string& name);
// Throws std::invalid_argument naming the first setting out of its range.
void validate(const TrackSettings& s);

// The sample point budget of the per-frame estimate and the interval solve.
SamplerSettings sampler_settings(const TrackSettings& s);

// 2D positions of a model landmark over frames (markers from the Clip Editor), soft terms.
struct JointTrack2D {
  int segment = 0;
  Vec3 p_segment = Vec3::Zero();
  std::map<int, Eigen::Vector2d> pixels;  // frame -> level-0 pixel (x right, y down)
  double weight = 1.0;                    // multiplies settings.joint_track_weight
  // Detections only (TrackInput::detections): the network's confidence per frame (missing: 1)
  // and the index of the left/right partner track in the same list (-1: none).
  std::map<int, double> confidence;
  int mirror = -1;
};

struct TrackInput {
  const Model* model = nullptr;
  Clip* clip = nullptr;
  std::vector<Camera> cameras;          // one (static) or one per clip frame (moving camera)
  std::map<int, Pose> keyframes;        // clip frame -> pose; at least one
  std::vector<SceneConstraint> scene_constraints;
  std::vector<JointTrack2D> joint_tracks;
  // A keypoint network's joints: their own evidence (detections.hpp), beside the markers above.
  std::vector<JointTrack2D> detections;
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

// Throws std::invalid_argument naming the bad part (camera, keyframe, constraint, setting).
void validate(const TrackInput& in, const TrackSettings& s);

}  // namespace reenact

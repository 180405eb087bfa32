// A keypoint network's 2D detections as evidence (layer "detections", under the per-frame
// estimate and the interval solve): unlike the artist's markers (trusted, plain quadratic), a
// detection counts by its confidence, its reprojection error goes through Tukey's loss (an
// outlier is rejected, not averaged in) and a left/right pair the network swapped is swapped
// back, or dropped when it cannot tell, frame by frame.
#pragma once

#include "reenact/align.hpp"
#include "reenact/camera.hpp"
#include "reenact/kinematics.hpp"
#include "reenact/robust_loss.hpp"
#include "reenact/track_input.hpp"

#include <vector>

namespace reenact {

// Tukey's cutoff in sigmas (95 % efficiency for Gaussian noise).
constexpr double kDetectionTukey = 4.685;

// The weight of one detection from the network's confidence: 0 below
// detection_min_confidence, else the confidence itself (linear: a joint the network gives 0.6
// counts a bit over half a sure one; its heatmap peak is roughly the chance of being right).
double detection_confidence_weight(const TrackSettings& s, double confidence);

// Which observation each detection track uses at one frame, decided on a pose: source[t] = t
// (as labelled), its mirror track (the labels swapped) or -1 (dropped: pair ambiguous, or no
// confident observation). `cam` is the level-0 camera of the frame.
struct DetectionLabels {
  int level = -1;                         // the pyramid level they were decided for
  std::vector<std::vector<int>> source;   // [frame index][track]
  int swapped = 0, dropped = 0;           // pairs, over all frames (for reports and tests)
};
std::vector<int> resolve_detection_labels(const Model& model, const Data& data, const Camera& cam,
                                          const std::vector<JointTrack2D>& dets, int frame, const TrackSettings& s,
                                          int* swapped = nullptr, int* dropped = nullptr);

// The detection rows at one frame, added to H (nv x nv), g and returned as cost: pixel residual
// e of each used detection, Tukey at kDetectionTukey x detection_sigma level pixels (the loss
// widens at coarse levels: coarse-to-fine, a far start is still pulled in), IRLS weight times
// detection_weight x confidence weight x unit (the photometric strength one observation is
// worth per px^2). detection_robust = 0: plain quadratic (for comparison).
double add_detection_rows(const Model& model, const Data& data, const Camera& level_cam, double level_scale,
                          const std::vector<JointTrack2D>& dets, const std::vector<int>& source, int frame,
                          const TrackSettings& s, double unit, MatX& H, VecX& g);

// The pose that best explains the confident detections at one frame, from `start` (labels
// decided there): align_to_2d (the prior toward `start` resolves depth), then the detections
// beyond Tukey's cutoff dropped and the labels decided again on the fit, once. `cam`: the
// level-0 camera. ok = false when fewer than kMinFitDetections are usable.
constexpr int kMinFitDetections = 6;
struct DetectionFit {
  Pose pose;
  double error_px = 0;  // mean reprojection error of the detections used, each capped at Tukey's cutoff
  int used = 0;
  bool ok = false;
};
DetectionFit fit_to_detections(const Model& model, const Camera& cam, const Pose& start,
                               const std::vector<JointTrack2D>& dets, int frame, const TrackSettings& s);

// Mean level-0 pixel error of a pose against the confident detections (labels decided on the
// pose), each capped at Tukey's cutoff; -1 when fewer than kMinFitDetections are usable.
double detection_error_px(const Model& model, const Camera& cam, const Pose& pose,
                          const std::vector<JointTrack2D>& dets, int frame, const TrackSettings& s);

// The detections over an interval [a, b] between keyframes Ka and Kb corrected by their offsets
// at the keyframes: per joint, offset = the keyframe pose's projection - the detection there,
// interpolated linearly in time (one keyframe's offset held when the other has none; an offset
// above detection_offset_max x the person's height in the image is a miss there, not used). A network's own joint convention
// (its hip is not the model's hip) and its steady bias on this person then no longer pull the
// pose off what the artist aligned.
std::vector<JointTrack2D> detections_offset_by_keyframes(const Model& model, const std::vector<JointTrack2D>& dets,
                                                         int a, const Pose& Ka, const Camera& cam_a, int b,
                                                         const Pose& Kb, const Camera& cam_b, const TrackSettings& s);

}  // namespace reenact

// A keypoint network's 2D detections as evidence (layer "detections", under the per-frame
// estimate and the interval solve): unlike the artist's markers (trusted, plain quadratic), a
// detection counts by its confidence, its reprojection error goes through Tukey's loss (an
// outlier is rejected, not averaged in) and a left/right pair the network swapped is swapped
// back, or dropped when it cannot tell, frame by frame.
#pragma once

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

}  // namespace reenact

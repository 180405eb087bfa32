// The tracker's one entry (layer "track", the top): track() runs the whole clip range: the
// stretches before the first and after the last keyframe by sequential tracking, every
// keyframe interval by the interval solve (full or paper mode), keyframes exact in the result.
// What it is given: track_input.hpp; the steps: frame_tracker -> sequence -> interval.
#pragma once

#include "reenact/interval.hpp"

namespace reenact {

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

TrackResult track(const TrackInput& in, const TrackSettings& settings, const ProgressFn& progress = {});

}  // namespace reenact

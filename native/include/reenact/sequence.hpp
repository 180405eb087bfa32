// Sequential tracking (layer "sequence"): the per-frame estimate frame after frame, forward or
// backward from a known pose, with divergence detection (NaN, an exploding residual, the body
// leaving the view, a jump no body makes in one frame). Its result, a Stretch, is also what the
// interval solve returns.
#pragma once

#include "reenact/frame_tracker.hpp"

#include <functional>

namespace reenact {

// Called once per tracked frame; return false to cancel (the frames done are returned).
using ProgressFn = std::function<bool(int frame, double residual)>;

// Poses and per-frame figures of one stretch of frames [first, first + poses.size()).
struct Stretch {
  int first = 0;
  std::vector<Pose> poses;
  std::vector<double> residual, confidence;
  std::vector<int> points;
  std::vector<MatX> H;     // per frame (paper mode): normal matrix of that frame's estimate
  std::vector<VecX> qdot;  // per frame: difference(previous pose, pose)
  int failed_frame = -1;   // frame where tracking diverged (poses stop before it)
  std::string error;
  bool read_error = false; // the failure was a frame that could not be read, not divergence
  bool cancelled = false;
  std::string warning;     // trouble the solve recovered from (the result holds every frame)
};

// A stretch holding only the keyframe `pose` at `frame`.
Stretch keyframe_stretch(int frame, const Pose& pose);

// Sequential per-frame tracking from `from` (pose known) to `to` (either direction), frames in
// between and `to` estimated. `before` is the pose at from - dir when known. `poll` is asked once
// per frame (frame, residual) and cancels when it returns false. The stretch holds frames
// between from and to inclusive, in time order, with `from` first when going forward.
Stretch track_sequence(const TrackInput& in, const TrackSettings& s, FrameTracker& tracker, int from, int to,
                       const Pose& pose_from, const Pose* before, const ProgressFn& poll);

}  // namespace reenact

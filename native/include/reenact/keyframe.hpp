// Keyframe constraint of seed §3.1: the motion over an interval between two keyframes must
// arrive at both. `paper`: eq. 13 linearised over the interval (the seed's baseline). `full`:
// all poses of the interval are unknowns, photometric terms link consecutive frames, the
// keyframes are hard (or weighted) terms; Gauss-Newton on the block-banded normal equations,
// started from forward tracking blended with backward tracking.
#pragma once

#include "reenact/track.hpp"

namespace reenact {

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

// Sequential per-frame tracking from `from` (pose known) to `to` (either direction), frames in
// between and `to` estimated. `before` is the pose at from - dir when known. `poll` is asked once
// per frame (frame, residual) and cancels when it returns false. The stretch holds frames
// between from and to inclusive, in time order, with `from` first when going forward.
Stretch track_sequence(const TrackInput& in, const TrackSettings& s, FrameTracker& tracker, int from, int to,
                       const Pose& pose_from, const Pose* before, const ProgressFn& poll);

// Interval [a, b] between keyframes Ka (at a) and Kb (at b).
Stretch solve_interval_full(const TrackInput& in, const TrackSettings& s, FrameTracker& tracker, int a, int b,
                            const Pose& Ka, const Pose& Kb, const Pose* before_a, const ProgressFn& poll);
Stretch solve_interval_paper(const TrackInput& in, const TrackSettings& s, FrameTracker& tracker, int a, int b,
                             const Pose& Ka, const Pose& Kb, const Pose* before_a, const ProgressFn& poll);

// Solves H x = g for a symmetric positive definite block-banded H: blocks[k][t] holds
// H(t, t + k) (k = 0..bandwidth), each n x n; cost linear in the number of blocks.
// Returns false when a pivot block is not positive definite.
bool solve_block_banded(const std::vector<std::vector<MatX>>& blocks, const std::vector<VecX>& g,
                        std::vector<VecX>& x);

}  // namespace reenact

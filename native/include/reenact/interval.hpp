// Keyframe intervals of seed §3.1 (layer "interval"): the motion over an interval between two
// keyframes must arrive at both. `paper`: eq. 13 linearised over the interval (the seed's
// baseline). `full`: all poses of the interval are unknowns; named cost terms (photometric pairs
// between consecutive frames, anchors against the keyframes' own images, the outline, smoothness,
// scene constraints, 2D joint tracks, the keyframes) build block-banded normal equations solved
// by Levenberg-Marquardt, in steps: start (tracking from both keyframes, or their
// interpolation), refine, check, fall back. interval.cpp lists the terms in accumulate_terms.
#pragma once

#include "reenact/sequence.hpp"

#include <map>

namespace reenact {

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

// The no-image baseline: keyframe poses interpolated per joint (geodesic) over [first, last],
// held outside them. Throws std::invalid_argument for no keyframes or last < first.
std::vector<Pose> interpolate_keyframes(const Model& model, const std::map<int, Pose>& keyframes, int first, int last);

}  // namespace reenact

#include "reenact/track.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace reenact {

const char* status_name(TrackStatus s) {
  switch (s) {
    case TrackStatus::Ok: return "ok";
    case TrackStatus::Cancelled: return "cancelled";
    case TrackStatus::Diverged: return "diverged";
    case TrackStatus::Failed: return "failed";
  }
  return "?";
}

TrackResult track(const TrackInput& in, const TrackSettings& settings, const ProgressFn& progress) {
  validate(in, settings);
  const Model& model = *in.model;
  Clip& clip = *in.clip;
  const int kfirst = in.keyframes.begin()->first, klast = in.keyframes.rbegin()->first;
  int first = in.first_frame >= 0 ? in.first_frame : kfirst;
  int last = in.last_frame >= 0 ? in.last_frame : (in.keyframes.size() > 1 ? klast : clip.frame_count() - 1);
  if (first > last) std::swap(first, last);
  if (last >= clip.frame_count())
    throw std::out_of_range(clip.path() + ": frame " + std::to_string(last) + " is past the end (clip has " +
                            std::to_string(clip.frame_count()) + " frames)");
  const int F = last - first + 1;
  TrackResult res;
  res.first_frame = first;
  res.poses.assign(F, Pose::rest(model));
  res.solved.assign(F, 0);
  res.residual = VecX::Constant(F, std::numeric_limits<double>::quiet_NaN());
  res.confidence = res.residual;
  res.points = Eigen::VectorXi::Zero(F);

  // Keyframes inside the range; the interval solve needs all its frames in the cache.
  std::vector<int> keys;
  for (const auto& kv : in.keyframes)
    if (kv.first >= first && kv.first <= last) keys.push_back(kv.first);
  int longest = 2;
  for (std::size_t i = 1; i < keys.size(); ++i) longest = std::max(longest, keys[i] - keys[i - 1] + 1);
  clip.reserve(std::size_t(longest) + 3);
  if (in.silhouette) in.silhouette->reserve(std::size_t(longest) + 3);

  FrameTracker tracker(model, settings);
  bool cancelled = false;
  auto poll = [&](int frame, double residual) {
    if (cancelled) return false;
    if (progress && !progress(frame, residual)) cancelled = true;
    return !cancelled;
  };
  auto store = [&](const Stretch& st) {
    for (std::size_t i = 0; i < st.poses.size(); ++i) {
      const int f = st.first + int(i) - first;
      if (f < 0 || f >= F) continue;
      res.poses[f] = st.poses[i];
      res.solved[f] = 1;
      res.residual[f] = st.residual[i];
      res.confidence[f] = st.confidence[i];
      res.points[f] = st.points[i];
    }
    if (!st.warning.empty()) res.warnings.push_back(st.warning);
    if (!st.error.empty() && res.error.empty()) {
      res.error = st.error;
      res.status = st.read_error ? TrackStatus::Failed : TrackStatus::Diverged;
    }
    if (st.cancelled) cancelled = true;
  };
  auto key_stretch = [&](int f) { return keyframe_stretch(f, in.keyframes.at(f)); };

  if (keys.empty()) {
    // The range holds no keyframe: start from the nearest one before (or after) it.
    auto it = in.keyframes.upper_bound(first);
    const bool before = it != in.keyframes.begin();
    const int k = before ? std::prev(it)->first : in.keyframes.begin()->first;
    Stretch st = before ? track_sequence(in, settings, tracker, k, last, in.keyframes.at(k), nullptr, poll)
                        : track_sequence(in, settings, tracker, k, first, in.keyframes.at(k), nullptr, poll);
    store(st);
  } else {
    // Before the first keyframe: backward tracking.
    if (keys.front() > first) {
      store(key_stretch(keys.front()));
      store(track_sequence(in, settings, tracker, keys.front(), first, in.keyframes.at(keys.front()), nullptr, poll));
    }
    for (std::size_t i = 0; i + 1 < keys.size() && !cancelled; ++i) {
      const int a = keys[i], b = keys[i + 1];
      const Pose* before = (a - 1 >= first && res.solved[a - 1 - first]) ? &res.poses[a - 1 - first] : nullptr;
      Pose before_copy;
      if (before) before_copy = *before;
      Stretch st = settings.mode == KeyframeMode::Full
                       ? solve_interval_full(in, settings, tracker, a, b, in.keyframes.at(a), in.keyframes.at(b),
                                             before ? &before_copy : nullptr, poll)
                       : solve_interval_paper(in, settings, tracker, a, b, in.keyframes.at(a), in.keyframes.at(b),
                                              before ? &before_copy : nullptr, poll);
      store(st);
    }
    if (!cancelled) {
      const int k = keys.back();
      store(key_stretch(k));
      if (k < last) {
        const Pose* before = (k - 1 >= first && res.solved[k - 1 - first]) ? &res.poses[k - 1 - first] : nullptr;
        Pose before_copy;
        if (before) before_copy = *before;
        store(track_sequence(in, settings, tracker, k, last, in.keyframes.at(k), before ? &before_copy : nullptr,
                             poll));
      }
    }
  }
  // Keyframes are exact in the result.
  for (int k : keys) {
    res.poses[k - first] = in.keyframes.at(k);
    if (!res.solved[k - first]) {
      res.solved[k - first] = 1;
      res.residual[k - first] = 0.0;
      res.confidence[k - first] = 1.0;
    }
  }
  res.frames_done = int(std::count(res.solved.begin(), res.solved.end(), 1));
  if (cancelled && res.status == TrackStatus::Ok) res.status = TrackStatus::Cancelled;
  return res;
}

}  // namespace reenact

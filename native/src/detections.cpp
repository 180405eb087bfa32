#include "reenact/detections.hpp"

#include <algorithm>
#include <cmath>

namespace reenact {

double detection_confidence_weight(const TrackSettings& s, double confidence) {
  if (!(confidence >= s.detection_min_confidence) || !(confidence > 0)) return 0.0;
  return std::min(confidence, 1.0);
}

namespace {

// The confident detection of track t at `frame`, or nullptr.
const Eigen::Vector2d* observed(const JointTrack2D& t, int frame, const TrackSettings& s) {
  auto f = t.pixels.find(frame);
  if (f == t.pixels.end()) return nullptr;
  auto c = t.confidence.find(frame);
  const double conf = c == t.confidence.end() ? 1.0 : c->second;
  return detection_confidence_weight(s, conf) > 0 ? &f->second : nullptr;
}

bool project(const Camera& cam, const Data& data, const JointTrack2D& t, Eigen::Vector2d& uv) {
  const Vec3 pc = cam.cam_from_world * (data.world_from_segment[t.segment] * t.p_segment);
  if (pc.z() <= 1e-3) return false;
  uv = Eigen::Vector2d(cam.f * pc.x() / pc.z() + cam.cx, cam.f * pc.y() / pc.z() + cam.cy);
  return true;
}

}  // namespace

std::vector<int> resolve_detection_labels(const Model&, const Data& data, const Camera& cam,
                                          const std::vector<JointTrack2D>& dets, int frame, const TrackSettings& s,
                                          int* swapped, int* dropped) {
  const int n = int(dets.size());
  std::vector<int> src(n, -1);
  for (int t = 0; t < n; ++t)
    if (observed(dets[t], frame, s)) src[t] = t;
  // A pair's labels are judged by the summed squared errors of both joints either way; a pair
  // already fitting within ~3 sigma keeps its labels (crossing legs in a side view fit both
  // ways: no reason to doubt the network there).
  const double fit2 = std::pow(3.0 * s.detection_sigma, 2);
  for (int t = 0; t < n; ++t) {
    const int m = dets[t].mirror;
    if (m <= t || m >= n) continue;  // each pair once
    const Eigen::Vector2d* Pt = observed(dets[t], frame, s);
    const Eigen::Vector2d* Pm = observed(dets[m], frame, s);
    if (!Pt && !Pm) continue;
    Eigen::Vector2d ut, um;
    if (!project(cam, data, dets[t], ut) || !project(cam, data, dets[m], um)) continue;
    double keep = 0, swap = 0;
    int k = 0;
    if (Pt) keep += (*Pt - ut).squaredNorm(), swap += (*Pt - um).squaredNorm(), ++k;
    if (Pm) keep += (*Pm - um).squaredNorm(), swap += (*Pm - ut).squaredNorm(), ++k;
    if (keep <= k * fit2 || swap >= keep) continue;  // as labelled
    if (swap < 0.25 * keep) {                        // markedly better swapped: half the RMS
      src[t] = Pm ? m : -1;
      src[m] = Pt ? t : -1;
      if (swapped) ++*swapped;
    } else {  // somewhat better swapped, neither fits: cannot tell which is which
      src[t] = src[m] = -1;
      if (dropped) ++*dropped;
    }
  }
  return src;
}

double add_detection_rows(const Model& model, const Data& data, const Camera& cam, double level_scale,
                          const std::vector<JointTrack2D>& dets, const std::vector<int>& source, int frame,
                          const TrackSettings& s, double unit, MatX& H, VecX& g) {
  double cost = 0;
  MatX J3(3, model.nv);
  const Tukey loss{kDetectionTukey * s.detection_sigma};  // in level pixels
  for (int t = 0; t < int(dets.size()) && t < int(source.size()); ++t) {
    if (source[t] < 0) continue;
    const JointTrack2D& obs = dets[source[t]];
    auto f = obs.pixels.find(frame);
    if (f == obs.pixels.end()) continue;
    auto c = obs.confidence.find(frame);
    const double wc = detection_confidence_weight(s, c == obs.confidence.end() ? 1.0 : c->second);
    if (wc <= 0) continue;
    const JointTrack2D& tr = dets[t];  // the model's joint; the observation may be its mirror's
    const Vec3 pw = data.world_from_segment[tr.segment] * tr.p_segment;
    const Vec3 pc = cam.cam_from_world * pw;
    if (pc.z() <= 1e-3) continue;
    const Eigen::Vector2d e =
        f->second * level_scale - Eigen::Vector2d(cam.f * pc.x() / pc.z() + cam.cx, cam.f * pc.y() / pc.z() + cam.cy);
    const double w0 = s.detection_weight * tr.weight * wc * unit / (s.detection_sigma * s.detection_sigma);
    const double r = e.norm();
    double wr = 1.0;
    if (s.detection_robust) {
      wr = loss.weight(r);
      cost += w0 * loss.cost(r);
    } else {
      cost += 0.5 * w0 * r * r;
    }
    if (wr <= 0) continue;
    point_jacobian(model, data, tr.segment, pw, J3);
    const Eigen::Matrix<double, 2, Eigen::Dynamic> P = pixel_jacobian(cam, pw, J3);
    H.noalias() += (w0 * wr) * P.transpose() * P;
    g.noalias() += (w0 * wr) * P.transpose() * e;
  }
  return cost;
}

namespace {

// The usable observations at one frame with the labels decided on `data`'s pose.
std::vector<JointObservation> observations(const Model& model, const Data& data, const Camera& cam,
                                           const std::vector<JointTrack2D>& dets, int frame, const TrackSettings& s,
                                           std::vector<int>* which = nullptr, std::vector<int>* from = nullptr) {
  const std::vector<int> src = resolve_detection_labels(model, data, cam, dets, frame, s);
  std::vector<JointObservation> obs;
  if (which) which->clear();
  if (from) from->clear();
  for (int t = 0; t < int(dets.size()); ++t) {
    if (src[t] < 0) continue;
    const JointTrack2D& o = dets[src[t]];
    auto f = o.pixels.find(frame);
    if (f == o.pixels.end()) continue;
    auto c = o.confidence.find(frame);
    const double wc = detection_confidence_weight(s, c == o.confidence.end() ? 1.0 : c->second);
    if (wc <= 0) continue;
    obs.push_back({dets[t].segment, dets[t].p_segment, f->second, wc * dets[t].weight});
    if (which) which->push_back(t);
    if (from) from->push_back(src[t]);
  }
  return obs;
}

std::vector<double> errors_px(const Data& data, const Camera& cam, const std::vector<JointObservation>& obs) {
  std::vector<double> e;
  for (const JointObservation& o : obs) {
    const Vec3 pc = cam.cam_from_world * (data.world_from_segment[o.segment] * o.p_segment);
    e.push_back(pc.z() <= 1e-3 ? 1e9
                               : (Eigen::Vector2d(cam.f * pc.x() / pc.z() + cam.cx, cam.f * pc.y() / pc.z() + cam.cy) -
                                  o.pixel)
                                     .norm());
  }
  return e;
}

// Mean error with each capped at Tukey's cutoff: a few joints far off count (a median would
// not see them), a network's miss counts no more than the cutoff.
double capped_mean(const std::vector<double>& v, double cap) {
  if (v.empty()) return -1;
  double sum = 0;
  for (double e : v) sum += std::min(e, cap);
  return sum / v.size();
}

}  // namespace

DetectionFit fit_to_detections(const Model& model, const Camera& cam, const Pose& start,
                               const std::vector<JointTrack2D>& dets, int frame, const TrackSettings& s) {
  DetectionFit out;
  out.pose = start;
  Data d(model);
  forward_kinematics(model, d, start);
  std::vector<JointObservation> obs = observations(model, d, cam, dets, frame, s);
  if (int(obs.size()) < kMinFitDetections) return out;
  AlignSettings as;
  as.iterations = 30;
  const double cutoff = kDetectionTukey * s.detection_sigma;
  Pose q = start;
  // Outliers (a joint put on something else) out by a cutoff shrinking to Tukey's, the labels
  // decided again on each fit: a wide first cut does not drop good joints a pulled fit misses.
  const double cuts[] = {4.0, 2.0, 1.0};
  for (int pass = 0; pass < 4; ++pass) {
    try {
      q = align_to_2d(model, cam, start, obs, as).pose;
    } catch (const std::invalid_argument&) {
      return out;  // the start is behind the camera: nothing to fit from
    }
    forward_kinematics(model, d, q);
    if (pass == 3 || !s.detection_robust) break;  // detection_robust = 0: every detection counts
    std::vector<JointObservation> again = observations(model, d, cam, dets, frame, s), kept;
    const std::vector<double> e = errors_px(d, cam, again);
    for (std::size_t i = 0; i < again.size(); ++i)
      if (e[i] <= cuts[pass] * cutoff) kept.push_back(again[i]);
    if (int(kept.size()) < kMinFitDetections) break;
    obs = std::move(kept);
  }
  out.pose = q;
  out.used = int(obs.size());
  out.error_px = capped_mean(errors_px(d, cam, obs), cutoff);
  out.ok = true;
  return out;
}

double detection_error_px(const Model& model, const Camera& cam, const Pose& pose,
                          const std::vector<JointTrack2D>& dets, int frame, const TrackSettings& s) {
  Data d(model);
  forward_kinematics(model, d, pose);
  const std::vector<JointObservation> obs = observations(model, d, cam, dets, frame, s);
  if (int(obs.size()) < kMinFitDetections) return -1;
  return capped_mean(errors_px(d, cam, obs), kDetectionTukey * s.detection_sigma);
}

std::vector<JointTrack2D> detections_offset_by_keyframes(const Model& model, const std::vector<JointTrack2D>& dets,
                                                         int a, const Pose& Ka, const Camera& cam_a, int b,
                                                         const Pose& Kb, const Camera& cam_b, const TrackSettings& s) {
  const int n = int(dets.size());
  std::vector<JointTrack2D> out = dets;
  if (b - a < 2) return out;
  // offs[k][t]: the offset of track t at keyframe k (a, b), when there is one
  std::vector<Eigen::Vector2d> off[2];
  std::vector<char> has[2];
  Data d(model);
  for (int k = 0; k < 2; ++k) {
    const Camera& cam = k == 0 ? cam_a : cam_b;
    const int frame = k == 0 ? a : b;
    forward_kinematics(model, d, k == 0 ? Ka : Kb);
    std::vector<int> which, from;
    const std::vector<JointObservation> obs = observations(model, d, cam, dets, frame, s, &which, &from);
    const std::vector<double> e = errors_px(d, cam, obs);
    off[k].assign(n, Eigen::Vector2d::Zero());
    has[k].assign(n, 0);
    // the person's height in the image: the keyframe pose's landmarks, top to bottom
    double y0 = 1e300, y1 = -1e300;
    for (const JointTrack2D& t : dets) {
      Eigen::Vector2d uv;
      if (project(cam, d, t, uv)) y0 = std::min(y0, uv.y()), y1 = std::max(y1, uv.y());
    }
    const double cap = s.detection_offset_max * std::max(y1 - y0, 0.0);
    for (std::size_t i = 0; i < obs.size(); ++i) {
      if (!(e[i] <= cap)) continue;
      Eigen::Vector2d uv;
      if (!project(cam, d, dets[which[i]], uv)) continue;
      // the offset belongs to the label the network gave (a pair it swapped at the keyframe:
      // the partner's track)
      const int t = from[i];
      off[k][t] = uv - obs[i].pixel;
      has[k][t] = 1;
    }
  }
  for (int t = 0; t < n; ++t) {
    if (!has[0][t] && !has[1][t]) continue;
    for (auto& px : out[t].pixels) {
      if (px.first <= a || px.first >= b) continue;
      const double u = double(px.first - a) / (b - a);
      const Eigen::Vector2d o = has[0][t] && has[1][t] ? Eigen::Vector2d((1 - u) * off[0][t] + u * off[1][t])
                                : has[0][t]           ? off[0][t]
                                                      : off[1][t];
      px.second += o;
    }
  }
  return out;
}

}  // namespace reenact

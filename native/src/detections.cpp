#include "reenact/detections.hpp"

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

}  // namespace reenact

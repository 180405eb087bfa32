// Test support: synthetic film clips of the robot model with textured solids, rendered through
// the model's own rasteriser (visibility.hpp BodyRaster::surface_at), moved by a known motion.
#pragma once

#include <opencv2/imgproc.hpp>

#include <cmath>
#include <functional>
#include <random>
#include <vector>

#include "reenact/body.hpp"
#include "reenact/kinematics.hpp"
#include "reenact/camera.hpp"
#include "reenact/visibility.hpp"
#include "cameras.hpp"
#include "test_clip.hpp"

namespace reenact_test {

using namespace reenact;


// Smooth "clothing" texture in segment coordinates (rings along the bone, stripes around it):
// strong gradients at a few pixels' scale, different per segment so parts are told apart.
inline float body_texture(int seg, const Vec3& p) {
  const double k = 2 * M_PI / 0.09;
  const double v = 0.42 + 0.04 * (seg % 5) + 0.16 * std::sin(k * p.x() + 1.3 * seg) * std::cos(0.8 * k * p.y() + 0.7 * seg) +
                   0.13 * std::sin(1.3 * k * p.z() + 0.45 * k * p.y() + seg) + 0.08 * std::cos(0.55 * k * p.y() + 2.1 * seg);
  return float(v);
}

inline float background_texture(double x, double y) {
  return float(0.22 + 0.04 * std::sin(x / 9.0) * std::cos(y / 13.0));
}

// One frame, supersampled `ss` x ss and area-averaged; optional Gaussian noise.
inline cv::Mat render_frame(const Model& model, const Pose& pose, const Camera& cam, int ss = 2, double noise = 0.0,
                            unsigned seed = 1) {
  Camera big = cam;
  big.f = cam.f * ss;
  big.cx = cam.cx * ss + 0.5 * (ss - 1);
  big.cy = cam.cy * ss + 0.5 * (ss - 1);
  big.width = cam.width * ss;
  big.height = cam.height * ss;
  Data data(model);
  forward_kinematics(model, data, pose);
  BodyRaster raster(model, 32);
  raster.render(model, data, big);
  cv::Mat img(big.height, big.width, CV_32F);
  for (int y = 0; y < big.height; ++y)
    for (int x = 0; x < big.width; ++x) {
      int seg;
      Vec3 p;
      double z;
      img.at<float>(y, x) = raster.surface_at(data, big, x, y, seg, p, z)
                                ? body_texture(seg, p)
                                : background_texture(double(x) / ss, double(y) / ss);
    }
  cv::Mat out;
  cv::resize(img, out, cv::Size(cam.width, cam.height), 0, 0, cv::INTER_AREA);
  if (noise > 0) {
    std::mt19937 rng(seed);
    std::normal_distribution<float> n(0.f, float(noise));
    for (int y = 0; y < out.rows; ++y)
      for (int x = 0; x < out.cols; ++x) out.at<float>(y, x) += n(rng);
  }
  return out;
}

// A clip of poses(t) written as a PGM sequence; returns the pattern path.
inline std::string render_clip(const std::string& dir, const Model& model, const std::vector<Pose>& poses,
                               const std::vector<Camera>& cams, double noise = 0.0) {
  std::vector<cv::Mat> frames;
  for (std::size_t t = 0; t < poses.size(); ++t)
    frames.push_back(render_frame(model, poses[t], cams.size() == 1 ? cams[0] : cams[t], 2, noise, unsigned(t + 1)));
  return write_sequence(dir, frames);
}

// Joint rotation from a rotation vector in the segment's rest frame.
inline void set_rotvec(const Model& m, Pose& p, const char* segment, const Vec3& w) {
  const int k = m.segment_index(segment);
  if (k < 0) throw std::runtime_error(std::string("test model has no segment ") + segment);
  p.rotations[k] = quat_exp(w);
}

// Mean 2D landmark error (pixels) between two poses.
inline double landmark_px_error(const Model& m, const Camera& cam, const Pose& a, const Pose& b) {
  Data da(m), db(m);
  forward_kinematics(m, da, a);
  forward_kinematics(m, db, b);
  const Points3 pa = landmark_positions(m, da), pb = landmark_positions(m, db);
  double e = 0;
  for (Eigen::Index i = 0; i < pa.rows(); ++i)
    e += (cam.project(pa.row(i).transpose()) - cam.project(pb.row(i).transpose())).norm();
  return e / std::max<Eigen::Index>(pa.rows(), 1);
}

}  // namespace reenact_test

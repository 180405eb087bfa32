// Test support: old-film damage added to a rendered clip (render_clip.hpp) where the test knows
// the frame: duplicated (a re-encoded copy), shifted (gate jitter), blank, ghosted (a mix of the
// neighbours) and spliced frames (another shot from a frame on).
#pragma once

#include <opencv2/imgproc.hpp>

#include <random>
#include <vector>

#include "render_clip.hpp"

namespace reenact_test {

// Independent grain of one frame (what a real copy of a frame does not have twice).
inline void add_grain(cv::Mat& f, double sigma, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> n(0.f, float(sigma));
  for (int y = 0; y < f.rows; ++y)
    for (int x = 0; x < f.cols; ++x) f.at<float>(y, x) += n(rng);
}

// A static textured wall behind (and, faintly, over) everything: phase correlation needs
// texture, and old films are shot against walls and streets.
inline void add_wall(std::vector<cv::Mat>& frames, unsigned seed = 7) {
  cv::Mat wall(frames[0].size(), CV_32F);
  cv::randu(wall, 0.0, 1.0);
  cv::theRNG().state = seed;
  cv::randu(wall, 0.0, 1.0);
  cv::GaussianBlur(wall, wall, cv::Size(0, 0), 1.5);
  cv::normalize(wall, wall, -0.25, 0.25, cv::NORM_MINMAX);
  for (cv::Mat& f : frames) f += wall;
}

// Frame k becomes a copy of frame `of` with the faint noise of a re-encoding.
inline void duplicate_frame(std::vector<cv::Mat>& frames, int k, int of) {
  frames[std::size_t(k)] = frames[std::size_t(of)].clone();
  add_grain(frames[std::size_t(k)], 0.002, unsigned(1000 + k));
}

// The whole image of frame k moved by (dx, dy) pixels: out(x) = in(x - d).
inline void shift_frame(std::vector<cv::Mat>& frames, int k, double dx, double dy) {
  cv::Mat out;
  const cv::Matx23d m(1, 0, dx, 0, 1, dy);
  cv::warpAffine(frames[std::size_t(k)], out, m, frames[std::size_t(k)].size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  frames[std::size_t(k)] = out;
}

inline void blank_frame(std::vector<cv::Mat>& frames, int k, float level = 0.85f) {
  frames[std::size_t(k)].setTo(level);
  add_grain(frames[std::size_t(k)], 0.004, unsigned(2000 + k));
}

// Frame k becomes a*frame(k-1) + (1-a)*frame(k+1).
inline void ghost_frame(std::vector<cv::Mat>& frames, int k, double a = 0.5) {
  frames[std::size_t(k)] = a * frames[std::size_t(k - 1)] + (1.0 - a) * frames[std::size_t(k + 1)];
}

// From frame k on, another shot: the rest of the clip turned upside down and mirrored, with a
// different wall.
inline void splice_at(std::vector<cv::Mat>& frames, int k) {
  cv::Mat wall(frames[0].size(), CV_32F);
  cv::theRNG().state = 99;
  cv::randu(wall, -0.1, 0.1);
  cv::GaussianBlur(wall, wall, cv::Size(0, 0), 3.0);
  for (std::size_t i = std::size_t(k); i < frames.size(); ++i) {
    cv::Mat f;
    cv::flip(frames[i], f, -1);
    frames[i] = f + wall;
  }
}

}  // namespace reenact_test

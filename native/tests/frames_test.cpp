#include "reenact/frames.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "support/test_clip.hpp"

using namespace reenact;
using reenact_test::temp_dir;

namespace {

// A smooth pattern whose bright blob sits at x = 20 + 3 * frame: tells frames apart.
cv::Mat pattern_frame(int frame, int w = 96, int h = 64) {
  cv::Mat img(h, w, CV_32F);
  const double cx = 20 + 3.0 * frame, cy = 30;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double d2 = (x - cx) * (x - cx) + (y - cy) * (y - cy);
      img.at<float>(y, x) = float(0.15 + 0.7 * std::exp(-d2 / (2 * 36.0)));
    }
  return img;
}

int brightest_column(const FramePyramid& p) {
  const ImageLevel& l = p.levels[0];
  int best = 0;
  float bv = -1;
  for (int x = 0; x < l.width; ++x) {
    const float v = l.data.ptr<float>(30)[3 * x];
    if (v > bv) bv = v, best = x;
  }
  return best;
}

}  // namespace

TEST(frames, ramp_gradients_and_bilinear_sampling_are_exact) {
  cv::Mat ramp(60, 80, CV_32F);
  for (int y = 0; y < 60; ++y)
    for (int x = 0; x < 80; ++x) ramp.at<float>(y, x) = float(0.01 * x + 0.004 * y);
  FramePyramid p = build_pyramid(ramp, 2, 0.8);
  ASSERT_EQ(p.levels.size(), 2u);
  float s[3];
  ASSERT_TRUE(p.levels[0].sample(40.25, 30.5, s));
  EXPECT_NEAR(s[0], 0.01 * 40.25 + 0.004 * 30.5, 1e-5);
  EXPECT_NEAR(s[1], 0.01, 1e-5);
  EXPECT_NEAR(s[2], 0.004, 1e-5);
  // Level 1 pixels are twice as large: gradients per level pixel double; coordinates map by
  // to_level.
  ASSERT_TRUE(p.levels[1].sample(to_level(40.0, 0.5), to_level(30.0, 0.5), s));
  EXPECT_EQ(p.levels[1].width, 40);
  EXPECT_NEAR(s[0], 0.01 * 40 + 0.004 * 30, 2e-4);
  EXPECT_NEAR(s[1], 0.02, 1e-4);
  EXPECT_NEAR(s[2], 0.008, 1e-4);
  EXPECT_FALSE(p.levels[0].sample(-0.1, 5, s));
  EXPECT_FALSE(p.levels[0].sample(79.0, 5, s));
}

TEST(frames, avi_reads_by_frame_number_in_any_order) {
  const std::string dir = temp_dir("frames_avi");
  std::vector<cv::Mat> frames;
  for (int i = 0; i < 12; ++i) frames.push_back(pattern_frame(i));
  const std::string path = reenact_test::write_avi(dir + "/clip.avi", frames);
  Clip clip(path);
  EXPECT_EQ(clip.frame_count(), 12);
  EXPECT_EQ(clip.width(), 96);
  EXPECT_EQ(clip.height(), 64);
  for (int i : {7, 2, 11, 3, 0, 9}) {
    auto p = clip.frame(i);
    EXPECT_EQ(p->frame, i);
    EXPECT_NEAR(brightest_column(*p), 20 + 3 * i, 1) << "frame " << i;
  }
}

TEST(frames, image_sequence_with_crop_and_scale) {
  const std::string dir = temp_dir("frames_seq");
  std::vector<cv::Mat> frames;
  for (int i = 0; i < 6; ++i) frames.push_back(pattern_frame(i));
  const std::string pattern = reenact_test::write_sequence(dir, frames);
  ClipOptions opt;
  opt.crop = cv::Rect(10, 4, 80, 56);
  opt.scale = 0.5;
  opt.blur_sigma = 0.0;
  Clip clip(pattern, opt);
  EXPECT_EQ(clip.frame_count(), 6);
  EXPECT_EQ(clip.width(), 40);
  EXPECT_EQ(clip.height(), 28);
  cv::Mat g = clip.grey(4);
  // Source pixel (x, y) lands at ((x - 10 + 0.5) * 0.5 - 0.5, ...): the blob centre (32, 30)
  // of frame 4 sits near (10.75, 12.75).
  cv::Point maxloc;
  cv::minMaxLoc(g, nullptr, nullptr, nullptr, &maxloc);
  EXPECT_NEAR(maxloc.x, 10.75, 1.0);
  EXPECT_NEAR(maxloc.y, 12.75, 1.0);
  // Opening by the first file of the sequence works too.
  Clip by_file(reenact_test::frame_path(dir, 0));
  EXPECT_EQ(by_file.frame_count(), 6);
}

TEST(frames, cache_is_bounded_and_reuses_decoded_frames) {
  const std::string dir = temp_dir("frames_lru");
  std::vector<cv::Mat> frames;
  for (int i = 0; i < 10; ++i) frames.push_back(pattern_frame(i));
  ClipOptions opt;
  opt.cache_frames = 3;
  Clip clip(reenact_test::write_sequence(dir, frames), opt);
  for (int i = 0; i < 10; ++i) clip.frame(i);
  EXPECT_EQ(clip.decoded(), 10u);
  clip.frame(9);
  clip.frame(8);
  EXPECT_EQ(clip.decoded(), 10u);  // still cached
  EXPECT_EQ(clip.hits(), 2u);
  clip.frame(0);                   // evicted long ago: decoded again
  EXPECT_EQ(clip.decoded(), 11u);
  EXPECT_EQ(brightest_column(*clip.frame(0)), 20);
}

TEST(frames, cache_is_bounded_in_bytes_too) {
  const std::string dir = temp_dir("frames_bytes");
  std::vector<cv::Mat> frames;
  for (int i = 0; i < 8; ++i) frames.push_back(pattern_frame(i));
  ClipOptions opt;
  const std::string path = reenact_test::write_sequence(dir, frames);
  Clip probe(path, opt);
  const std::size_t one = pyramid_bytes(*probe.frame(0));
  opt.cache_bytes = 3 * one + one / 2;  // room for three pyramids, though 48 frames are allowed
  Clip clip(path, opt);
  clip.reserve(8);                      // an interval asks for all of them: memory wins
  for (int i = 0; i < 8; ++i) clip.frame(i);
  EXPECT_LE(clip.cached_bytes(), opt.cache_bytes);
  EXPECT_EQ(clip.cached_bytes(), 3 * one);
  clip.frame(0);                        // evicted: decoded again, correctly
  EXPECT_EQ(clip.decoded(), 9u);
  EXPECT_EQ(brightest_column(*clip.frame(0)), 20);
  opt.cache_bytes = 1;                  // never below two frames (a pair term needs both)
  Clip tiny(path, opt);
  for (int i = 0; i < 3; ++i) tiny.frame(i);
  EXPECT_EQ(tiny.cached_bytes(), 2 * one);
}

TEST(frames, errors_name_the_file_and_frame) {
  const std::string dir = temp_dir("frames_err");
  try {
    Clip c(dir + "/missing.mp4");
    FAIL() << "no throw";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("missing.mp4"), std::string::npos) << e.what();
  }
  { std::ofstream(dir + "/empty.avi").close(); }
  try {
    Clip c(dir + "/empty.avi");
    FAIL() << "no throw";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("empty.avi"), std::string::npos) << e.what();
  }
  std::vector<cv::Mat> frames;
  for (int i = 0; i < 6; ++i) frames.push_back(pattern_frame(i));
  const std::string pattern = reenact_test::write_sequence(dir, frames);
  {  // corrupt frame 3: a PGM header promising more bytes than there are
    std::ofstream f(reenact_test::frame_path(dir, 3), std::ios::binary | std::ios::trunc);
    f << "P5\n96 64\n255\n" << std::string(100, 'x');
  }
  Clip clip(pattern);
  EXPECT_NO_THROW(clip.frame(2));
  try {
    clip.frame(3);
    FAIL() << "no throw";
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("frame 3"), std::string::npos) << msg;
    EXPECT_NE(msg.find("frame_%04d.pgm"), std::string::npos) << msg;
  }
  EXPECT_NO_THROW(clip.frame(4));  // the clip stays usable after the bad frame
  try {
    clip.frame(clip.frame_count());
    FAIL() << "no throw";
  } catch (const std::out_of_range& e) {
    EXPECT_NE(std::string(e.what()).find("past the end"), std::string::npos) << e.what();
  }
}

// Old-film damage on rendered clips: each kind added at a known frame is found there, the clean
// clip raises nothing, and an added shift is measured.
#include <gtest/gtest.h>

#include <set>

#include "reenact/damage.hpp"
#include "support/damage_clip.hpp"

using namespace reenact;
using namespace reenact_test;

namespace {

const int kFrames = 32;

// A walk across the frame (arms and legs swing) rendered with independent grain per frame.
std::vector<cv::Mat> walk_frames() {
  static std::vector<cv::Mat> cached;
  if (!cached.empty()) {
    std::vector<cv::Mat> copy;
    for (const cv::Mat& f : cached) copy.push_back(f.clone());
    return copy;
  }
  Model model = standard_human(1.75);
  // A small figure in front of a textured wall, as in the films: the wall decides the global shift.
  const Camera cam = look_at(Vec3(0.3, -8.0, 1.1), Vec3(0, 0, 0.95), 300, 240, 180);
  for (int t = 0; t < kFrames; ++t) {
    Pose p = Pose::rest(model);
    const double s = std::sin(0.5 * t);
    p.root_translation += Vec3(-0.6 + 0.04 * t, 0, 0);
    set_rotvec(model, p, "thigh.L", Vec3(0.45 * s, 0, 0));
    set_rotvec(model, p, "thigh.R", Vec3(-0.45 * s, 0, 0));
    set_rotvec(model, p, "upper_arm.L", Vec3(-0.4 * s, 0, 0));
    set_rotvec(model, p, "upper_arm.R", Vec3(0.4 * s, 0, 0));
    cached.push_back(render_frame(model, p, cam, 2, 0.0));
  }
  add_wall(cached);
  for (int t = 0; t < kFrames; ++t) add_grain(cached[std::size_t(t)], 0.02, unsigned(t + 1));
  return walk_frames();
}

DamageReport analyse(const std::vector<cv::Mat>& frames, const std::string& name) {
  const std::string dir = temp_dir(name);
  Clip clip(write_sequence(dir, frames));
  return analyse_damage(clip, 0, -1);
}

std::set<int> flagged(const DamageReport& r, bool FrameDamage::*flag) {
  std::set<int> s;
  for (const FrameDamage& f : r.frames)
    if (f.*flag) s.insert(f.frame);
  return s;
}

std::set<int> duplicates(const DamageReport& r) {
  std::set<int> s;
  for (const FrameDamage& f : r.frames)
    if (f.duplicate_of >= 0) s.insert(f.frame);
  return s;
}

}  // namespace

TEST(damage, clean_clip_raises_nothing) {
  const DamageReport r = analyse(walk_frames(), "damage_clean");
  ASSERT_EQ(int(r.frames.size()), kFrames);
  EXPECT_TRUE(duplicates(r).empty());
  EXPECT_TRUE(flagged(r, &FrameDamage::blank).empty());
  EXPECT_TRUE(flagged(r, &FrameDamage::ghost).empty());
  EXPECT_TRUE(flagged(r, &FrameDamage::splice).empty());
  EXPECT_TRUE(flagged(r, &FrameDamage::foreign).empty());
  for (const FrameDamage& f : r.frames) EXPECT_LT(f.offset_px.norm(), 0.5) << "frame " << f.frame;
}

TEST(damage, each_kind_found_at_its_frame) {
  std::vector<cv::Mat> f = walk_frames();
  duplicate_frame(f, 5, 4);
  duplicate_frame(f, 12, 11);
  duplicate_frame(f, 13, 11);  // a triple: 12 and 13 both repeat 11
  shift_frame(f, 8, 4.0, -2.5);
  shift_frame(f, 17, -3.0, 3.5);
  blank_frame(f, 15);
  ghost_frame(f, 21);
  splice_at(f, 26);
  const DamageReport r = analyse(f, "damage_all");
  ASSERT_EQ(int(r.frames.size()), kFrames);
  EXPECT_EQ(duplicates(r), (std::set<int>{5, 12, 13}));
  EXPECT_EQ(r.frames[5].duplicate_of, 4);
  EXPECT_EQ(r.frames[12].duplicate_of, 11);
  EXPECT_EQ(r.frames[13].duplicate_of, 11);
  EXPECT_EQ(flagged(r, &FrameDamage::blank), (std::set<int>{15}));
  EXPECT_EQ(flagged(r, &FrameDamage::ghost), (std::set<int>{21}));
  EXPECT_NEAR(r.frames[21].ghost_mix, 0.5, 0.15);
  EXPECT_EQ(flagged(r, &FrameDamage::splice), (std::set<int>{26}));
  EXPECT_TRUE(flagged(r, &FrameDamage::foreign).empty());
  EXPECT_NEAR(r.frames[8].offset_px.x(), 4.0, 0.5);
  EXPECT_NEAR(r.frames[8].offset_px.y(), -2.5, 0.5);
  EXPECT_NEAR(r.frames[17].offset_px.x(), -3.0, 0.5);
  EXPECT_NEAR(r.frames[17].offset_px.y(), 3.5, 0.5);
  for (const FrameDamage& d : r.frames)
    if (d.frame != 8 && d.frame != 17) EXPECT_LT(d.offset_px.norm(), 1.0) << "frame " << d.frame;
  // The frame after the blank one is measured against the frame before it.
  EXPECT_LT(r.frames[16].shift_px.norm(), 0.5);
}

TEST(damage, lone_foreign_frame_is_not_a_splice) {
  std::vector<cv::Mat> f = walk_frames();
  cv::Mat other;
  cv::flip(f[10], other, -1);
  f[10] = other;
  const DamageReport r = analyse(f, "damage_foreign");
  EXPECT_EQ(flagged(r, &FrameDamage::foreign), (std::set<int>{10}));
  EXPECT_TRUE(flagged(r, &FrameDamage::splice).empty());
}

TEST(damage, kept_frames_view) {
  const std::string dir = temp_dir("damage_view");
  std::vector<cv::Mat> f = walk_frames();
  f.resize(6);
  Clip clip(write_sequence(dir, f));
  clip.keep_frames({0, 2, 3, 5});
  EXPECT_EQ(clip.frame_count(), 4);
  EXPECT_EQ(clip.video_frame(1), 2);
  EXPECT_EQ(clip.frame(3)->frame, 5);
  Clip all(write_sequence(dir, f));
  EXPECT_EQ(cv::norm(clip.grey(1), all.grey(2), cv::NORM_INF), 0.0);
  EXPECT_THROW(clip.frame(4), std::out_of_range);
  EXPECT_THROW(clip.keep_frames({0, 3, 2}), std::invalid_argument);
  EXPECT_THROW(clip.keep_frames({0, 6}), std::out_of_range);
  clip.keep_frames({});
  EXPECT_EQ(clip.frame_count(), 6);
  // Raw statistics are from before normalisation.
  blank_frame(f, 4);
  Clip blanked(write_sequence(temp_dir("damage_view_blank"), f));
  EXPECT_LT(blanked.raw_stats(4).stddev, 0.01);
  EXPECT_GT(blanked.raw_stats(3).stddev, 0.03);
}

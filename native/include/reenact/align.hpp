// Alignment from 2D joints (seed Fig. 5): named 2D joint positions at one frame -> a 3D pose of
// the robot model, by Levenberg-Marquardt on the reprojection error, from a starting pose. Bone
// lengths stay fixed (the model is rigid per segment); joint limits are kept and a pose prior
// toward the start resolves the depth ambiguity of a single view.
#pragma once

#include "reenact/kinematics.hpp"
#include "reenact/camera.hpp"

#include <string>
#include <vector>

namespace reenact {

struct JointObservation {
  int segment = 0;
  Vec3 p_segment = Vec3::Zero();   // the joint as a point on a segment (a model landmark)
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
  double weight = 1.0;
};

struct AlignSettings {
  int iterations = 100;
  // Pull toward the start pose, as a ratio of pixel errors: a change that moves the body by
  // d pixels in the image costs prior_weight * d^2 (the reprojection costs its pixels^2).
  double prior_weight = 0.01;
  double refine_prior_factor = 0.02;  // second pass: prior_weight times this
  bool fix_root_translation = false;
  bool fix_root_rotation = false;
  double tolerance = 1e-6;         // stop when a step changes the cost by less than this fraction
};

struct AlignResult {
  Pose pose;
  double rms_px = 0.0;             // reprojection RMS over the observations, pixels
  int iterations = 0;
};

// Throws std::invalid_argument naming the bad observation (segment range, NaN, behind camera).
AlignResult align_to_2d(const Model& model, const Camera& camera, const Pose& start,
                        const std::vector<JointObservation>& joints, const AlignSettings& settings = AlignSettings());

}  // namespace reenact

// Robot model: structure and the standard human.
#include "reenact/body.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace reenact {

// ---------------------------------------------------------------------------------------------
// Model

int Model::segment_index(const std::string& name) const {
  for (std::size_t i = 0; i < segments.size(); ++i)
    if (segments[i].name == name) return static_cast<int>(i);
  return -1;
}

int Model::landmark_index(const std::string& name) const {
  for (std::size_t i = 0; i < landmarks.size(); ++i)
    if (landmarks[i].name == name) return static_cast<int>(i);
  return -1;
}

int Model::add_segment(const Segment& s_in) {
  Segment s = s_in;
  const int index = static_cast<int>(segments.size());
  if (index == 0) {
    if (s.parent != -1) throw std::invalid_argument("add_segment: the first segment must be the root (parent -1)");
    s.joint = JointType::Root;
  } else {
    if (s.parent < 0 || s.parent >= index)
      throw std::invalid_argument("add_segment: segment '" + s.name + "' has parent " +
                                  std::to_string(s.parent) + "; parents must come first (depth-first order)");
    if (s.joint == JointType::Root)
      throw std::invalid_argument("add_segment: only the first segment may have a Root joint ('" + s.name + "')");
  }
  if (s.name.empty()) throw std::invalid_argument("add_segment: segment name is empty");
  if (segment_index(s.name) >= 0) throw std::invalid_argument("add_segment: duplicate segment name '" + s.name + "'");
  if (s.joint == JointType::Hinge) {
    const double n = s.hinge_axis.norm();
    if (!(n > 1e-12)) throw std::invalid_argument("add_segment: hinge axis of '" + s.name + "' is zero");
    s.hinge_axis /= n;
  }
  s.nv = s.joint == JointType::Root ? 6 : s.joint == JointType::Ball ? 3 : 1;
  s.idx_v = nv;
  nv += s.nv;
  segments.push_back(s);
  std::vector<int> chain;
  if (s.parent >= 0) chain = support[s.parent];
  chain.push_back(index);
  support.push_back(std::move(chain));
  return index;
}

Pose Pose::rest(const Model& model) {
  Pose p;
  p.rotations.assign(model.size(), Quat::Identity());
  if (!model.segments.empty()) p.root_translation = model.segments[0].parent_from_segment_rest.translation();
  return p;
}

// ---------------------------------------------------------------------------------------------
// The standard human

namespace {

struct JointDefault {
  const char* name;
  double x, y, z;  // metres, for a 1.75 m human, facing -Y, A-pose (arms 45 degrees down)
};

constexpr double kRefHeight = 1.75;
constexpr double kA = 0.70710678118654752;  // cos 45, the A-pose arm direction

const JointDefault kJoints[] = {
    {"pelvis", 0, 0, 0.97},
    {"abdomen", 0, 0, 1.09},
    {"chest", 0, 0, 1.24},
    {"neck", 0, 0, 1.45},
    {"head", 0, 0, 1.53},
    {"head_top", 0, 0, 1.75},
    {"left_shoulder", 0.18, 0, 1.42},
    {"left_elbow", 0.18 + 0.29 * kA, 0, 1.42 - 0.29 * kA},
    {"left_wrist", 0.18 + 0.55 * kA, 0, 1.42 - 0.55 * kA},
    {"left_hand_tip", 0.18 + 0.73 * kA, 0, 1.42 - 0.73 * kA},
    {"right_shoulder", -0.18, 0, 1.42},
    {"right_elbow", -0.18 - 0.29 * kA, 0, 1.42 - 0.29 * kA},
    {"right_wrist", -0.18 - 0.55 * kA, 0, 1.42 - 0.55 * kA},
    {"right_hand_tip", -0.18 - 0.73 * kA, 0, 1.42 - 0.73 * kA},
    {"left_hip", 0.09, 0, 0.92},
    {"left_knee", 0.09, 0, 0.50},
    {"left_ankle", 0.09, 0, 0.08},
    {"left_toe", 0.10, -0.17, 0.02},
    {"right_hip", -0.09, 0, 0.92},
    {"right_knee", -0.09, 0, 0.50},
    {"right_ankle", -0.09, 0, 0.08},
    {"right_toe", -0.10, -0.17, 0.02},
};

enum class Hint { Forward, Backward, Down };

struct SegmentDef {
  const char* name;
  const char* parent;
  JointType joint;
  const char* from;  // joint at the segment origin
  const char* to;    // joint the +Y axis points at
  Hint z_hint;
  SolidType solid;
  double rb_x, rb_z, rt_x, rt_z;  // solid radii (x, z) at base and tip, metres at 1.75 m
  double lo_x, lo_y, lo_z, hi_x, hi_y, hi_z;  // limits on the rotation vector (hinge: x only)
};

// Limits in radians on the rotation vector in the segment frame: X flexion (forward for torso,
// neck, head and arms), Y twist about the bone, Z sideways. Generous on purpose: they stop
// impossible poses, they must not fight a real actor.
const SegmentDef kSegments[] = {
    {"pelvis", "", JointType::Root, "pelvis", "abdomen", Hint::Forward, SolidType::TaperedCylinder,
     0.15, 0.10, 0.14, 0.095, 0, 0, 0, 0, 0, 0},
    {"abdomen", "pelvis", JointType::Ball, "abdomen", "chest", Hint::Forward, SolidType::TaperedCylinder,
     0.14, 0.095, 0.145, 0.10, -0.5, -0.6, -0.5, 0.9, 0.6, 0.5},
    {"chest", "abdomen", JointType::Ball, "chest", "neck", Hint::Forward, SolidType::TaperedCylinder,
     0.15, 0.10, 0.17, 0.095, -0.4, -0.6, -0.4, 0.6, 0.6, 0.4},
    {"neck", "chest", JointType::Ball, "neck", "head", Hint::Forward, SolidType::TaperedCylinder,
     0.055, 0.055, 0.05, 0.05, -0.7, -0.9, -0.6, 0.8, 0.9, 0.6},
    {"head", "neck", JointType::Ball, "head", "head_top", Hint::Forward, SolidType::Ellipsoid,
     0.08, 0.10, 0.08, 0.10, -0.6, -0.7, -0.5, 0.6, 0.7, 0.5},
    {"upper_arm.L", "chest", JointType::Ball, "left_shoulder", "left_elbow", Hint::Forward,
     SolidType::TaperedCylinder, 0.05, 0.05, 0.04, 0.04, -1.3, -1.6, -2.4, 3.1, 1.6, 2.4},
    {"forearm.L", "upper_arm.L", JointType::Hinge, "left_elbow", "left_wrist", Hint::Forward,
     SolidType::TaperedCylinder, 0.04, 0.04, 0.028, 0.025, -0.1, 0, 0, 2.7, 0, 0},
    {"hand.L", "forearm.L", JointType::Ball, "left_wrist", "left_hand_tip", Hint::Forward,
     SolidType::TaperedCylinder, 0.015, 0.045, 0.012, 0.035, -1.3, -1.6, -0.7, 1.3, 1.6, 0.7},
    {"upper_arm.R", "chest", JointType::Ball, "right_shoulder", "right_elbow", Hint::Forward,
     SolidType::TaperedCylinder, 0.05, 0.05, 0.04, 0.04, -1.3, -1.6, -2.4, 3.1, 1.6, 2.4},
    {"forearm.R", "upper_arm.R", JointType::Hinge, "right_elbow", "right_wrist", Hint::Forward,
     SolidType::TaperedCylinder, 0.04, 0.04, 0.028, 0.025, -0.1, 0, 0, 2.7, 0, 0},
    {"hand.R", "forearm.R", JointType::Ball, "right_wrist", "right_hand_tip", Hint::Forward,
     SolidType::TaperedCylinder, 0.015, 0.045, 0.012, 0.035, -1.3, -1.6, -0.7, 1.3, 1.6, 0.7},
    {"thigh.L", "pelvis", JointType::Ball, "left_hip", "left_knee", Hint::Backward,
     SolidType::TaperedCylinder, 0.085, 0.085, 0.055, 0.055, -2.3, -0.9, -1.0, 0.7, 0.9, 1.0},
    {"shin.L", "thigh.L", JointType::Hinge, "left_knee", "left_ankle", Hint::Backward,
     SolidType::TaperedCylinder, 0.055, 0.055, 0.04, 0.04, -0.1, 0, 0, 2.7, 0, 0},
    {"foot.L", "shin.L", JointType::Ball, "left_ankle", "left_toe", Hint::Down, SolidType::TaperedCylinder,
     0.04, 0.04, 0.045, 0.015, -1.0, -0.5, -0.6, 0.9, 0.5, 0.6},
    {"thigh.R", "pelvis", JointType::Ball, "right_hip", "right_knee", Hint::Backward,
     SolidType::TaperedCylinder, 0.085, 0.085, 0.055, 0.055, -2.3, -0.9, -1.0, 0.7, 0.9, 1.0},
    {"shin.R", "thigh.R", JointType::Hinge, "right_knee", "right_ankle", Hint::Backward,
     SolidType::TaperedCylinder, 0.055, 0.055, 0.04, 0.04, -0.1, 0, 0, 2.7, 0, 0},
    {"foot.R", "shin.R", JointType::Ball, "right_ankle", "right_toe", Hint::Down, SolidType::TaperedCylinder,
     0.04, 0.04, 0.045, 0.015, -1.0, -0.5, -0.6, 0.9, 0.5, 0.6},
};

// Joints whose names end a segment without starting another: landmarks at the segment tip.
struct TipDef {
  const char* name;
  const char* segment;
};
const TipDef kTips[] = {{"head_top", "head"},
                        {"left_hand_tip", "hand.L"},
                        {"right_hand_tip", "hand.R"},
                        {"left_toe", "foot.L"},
                        {"right_toe", "foot.R"}};

int joint_default_index(const std::string& name) {
  for (std::size_t i = 0; i < std::size(kJoints); ++i)
    if (name == kJoints[i].name) return static_cast<int>(i);
  return -1;
}

Vec3 hint_vector(Hint h) {
  switch (h) {
    case Hint::Forward: return -Vec3::UnitY();
    case Hint::Backward: return Vec3::UnitY();
    case Hint::Down: return -Vec3::UnitZ();
  }
  return Vec3::UnitZ();
}

// Rest frame: +Y along the bone, +Z the hint made orthogonal to Y, X = Y x Z.
Eigen::Matrix3d bone_frame(const Vec3& y_dir, const Vec3& hint, const std::string& name) {
  const double len = y_dir.norm();
  if (!(len > 1e-6)) throw std::invalid_argument("human_from_joints: segment '" + name + "' has zero length");
  const Vec3 y = y_dir / len;
  Vec3 z = hint - hint.dot(y) * y;
  if (z.norm() < 1e-3) {
    // Bone along the hint (e.g. an arm pointing straight forward): fall back to world up/down.
    const Vec3 alt = std::abs(y.z()) < 0.9 ? Vec3::UnitZ() : Vec3::UnitX();
    z = alt - alt.dot(y) * y;
  }
  z.normalize();
  Eigen::Matrix3d R;
  R.col(0) = y.cross(z);
  R.col(1) = y;
  R.col(2) = z;
  return R;
}

}  // namespace

HumanJoints standard_human_joints(double height) {
  if (!(height > 0.1 && height < 5.0))
    throw std::invalid_argument("standard_human_joints: height " + std::to_string(height) + " m is not plausible");
  const double s = height / kRefHeight;
  HumanJoints j;
  for (const auto& d : kJoints) {
    j.names.emplace_back(d.name);
    j.positions.emplace_back(s * d.x, s * d.y, s * d.z);
  }
  return j;
}

Model human_from_joints(const HumanJoints& joints) {
  if (joints.names.size() != joints.positions.size())
    throw std::invalid_argument("human_from_joints: " + std::to_string(joints.names.size()) + " names but " +
                                std::to_string(joints.positions.size()) + " positions");
  const std::size_t nj = std::size(kJoints);
  std::vector<Vec3> pos(nj, Vec3::Zero());
  std::vector<bool> have(nj, false);
  for (std::size_t i = 0; i < joints.names.size(); ++i) {
    const int k = joint_default_index(joints.names[i]);
    if (k < 0) continue;  // extra joints (fingers, clavicles...) are not part of this model
    if (!joints.positions[i].allFinite())
      throw std::invalid_argument("human_from_joints: joint '" + joints.names[i] + "' is not finite");
    pos[k] = joints.positions[i];
    have[k] = true;
  }
  // Fit scale + translation of the standard joints to the present ones (arms left out of the
  // scale when enough others exist: their rest direction, A- or T-pose, varies).
  std::vector<int> fit;
  for (std::size_t k = 0; k < nj; ++k)
    if (have[k] && std::string(kJoints[k].name).find("shoulder") == std::string::npos &&
        std::string(kJoints[k].name).find("elbow") == std::string::npos &&
        std::string(kJoints[k].name).find("wrist") == std::string::npos &&
        std::string(kJoints[k].name).find("hand") == std::string::npos)
      fit.push_back(static_cast<int>(k));
  if (fit.size() < 2) {
    fit.clear();
    for (std::size_t k = 0; k < nj; ++k)
      if (have[k]) fit.push_back(static_cast<int>(k));
  }
  double scale = 1.0;
  Vec3 offset = Vec3::Zero();
  if (fit.size() >= 2) {
    Vec3 mu_s = Vec3::Zero(), mu_t = Vec3::Zero();
    for (int k : fit) {
      mu_s += Vec3(kJoints[k].x, kJoints[k].y, kJoints[k].z);
      mu_t += pos[k];
    }
    mu_s /= fit.size();
    mu_t /= fit.size();
    double num = 0, den = 0;
    for (int k : fit) {
      const Vec3 a = Vec3(kJoints[k].x, kJoints[k].y, kJoints[k].z) - mu_s;
      num += a.dot(pos[k] - mu_t);
      den += a.squaredNorm();
    }
    if (den > 1e-12 && num > 0) scale = num / den;
    offset = mu_t - scale * mu_s;
  } else if (fit.size() == 1) {
    offset = pos[fit[0]] - Vec3(kJoints[fit[0]].x, kJoints[fit[0]].y, kJoints[fit[0]].z);
  }
  for (std::size_t k = 0; k < nj; ++k)
    if (!have[k]) pos[k] = scale * Vec3(kJoints[k].x, kJoints[k].y, kJoints[k].z) + offset;

  auto P = [&](const char* name) { return pos[joint_default_index(name)]; };

  Model model;
  std::vector<Eigen::Matrix3d> world_R_rest;
  for (const auto& d : kSegments) {
    Segment s;
    s.name = d.name;
    s.parent = d.parent[0] ? model.segment_index(d.parent) : -1;
    s.joint = d.joint;
    const Vec3 origin = P(d.from);
    const Vec3 bone = P(d.to) - origin;
    Vec3 hint = hint_vector(d.z_hint);
    if (d.joint == JointType::Hinge && s.parent >= 0) {
      // A rest pose with the elbow/knee already bent fixes the hinge: its axis is normal to the
      // plane of the two bones, flexion towards the side the limb already bends to (sign kept
      // from the anatomical hint, so a hyperextended rest does not flip it).
      const Vec3 u = (P(d.from) - P(kSegments[s.parent].from)).normalized();
      const Vec3 f = bone.normalized();
      const Vec3 bend = -(u - u.dot(f) * f);
      if (bend.norm() > std::sin(0.15)) hint = bend.dot(hint) >= 0.0 ? bend : Vec3(-bend);
    }
    const Eigen::Matrix3d R = bone_frame(bone, hint, d.name);
    Isometry3 world_from_rest = Isometry3::Identity();
    world_from_rest.linear() = R;
    world_from_rest.translation() = origin;
    if (s.parent < 0) {
      s.parent_from_segment_rest = world_from_rest;
    } else {
      Isometry3 world_from_parent = Isometry3::Identity();
      world_from_parent.linear() = world_R_rest[s.parent];
      world_from_parent.translation() = P(kSegments[s.parent].from);
      s.parent_from_segment_rest = world_from_parent.inverse() * world_from_rest;
    }
    s.hinge_axis = Vec3::UnitX();
    s.lower_limit = Vec3(d.lo_x, d.lo_y, d.lo_z);
    s.upper_limit = Vec3(d.hi_x, d.hi_y, d.hi_z);
    if (d.joint == JointType::Root) {
      s.lower_limit = Vec3::Constant(-M_PI);
      s.upper_limit = Vec3::Constant(M_PI);
    }
    s.solid.type = d.solid;
    s.solid.length = bone.norm();
    s.solid.radii_base = scale * Eigen::Vector2d(d.rb_x, d.rb_z);
    s.solid.radii_tip = scale * Eigen::Vector2d(d.rt_x, d.rt_z);
    world_R_rest.push_back(R);
    model.add_segment(s);
  }
  // Landmarks: every joint at the origin of the segment it starts, tips at segment ends.
  for (std::size_t k = 0; k < model.size(); ++k)
    model.landmarks.push_back({kSegments[k].from, static_cast<int>(k), Vec3::Zero()});
  for (const auto& t : kTips) {
    const int k = model.segment_index(t.segment);
    model.landmarks.push_back({t.name, k, Vec3(0, model.segments[k].solid.length, 0)});
  }
  return model;
}

Model standard_human(double height) { return human_from_joints(standard_human_joints(height)); }

}  // namespace reenact

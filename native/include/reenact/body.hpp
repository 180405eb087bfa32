// The robot model of seed §2.1 (layer "model"): a tree of rigid segments, each with a joint frame
// and a solid, its landmarks, a Pose, and the standard human. Evaluating it (forward kinematics,
// Jacobians, the pose manifold) is kinematics.hpp, one layer up.
//
// Conventions (shared with the add-on; see README "Design"):
//  - World: right-handed, Z up, metres. The standard human stands at the origin facing -Y
//    (Blender's front view).
//  - Segment frame: origin at the segment's joint, +Y along the segment towards its child
//    (as a Blender bone), so a segment's rest frame is the bone's rest matrix.
//  - Model (fixed structure) and Data (one evaluation's results) are separate, as in Pinocchio.
//  - Pose: per segment a unit quaternion relative to the rest frame (== a pose bone's
//    rotation_quaternion), plus the root translation in world coordinates.
//  - Motion increment qdot (size nv): root [v_world(3), omega_body(3)], then per joint its free
//    rotational axes in the segment's (moved) frame: ball 3, hinge 1.
//    integrate: R_k <- R_k * exp(omega_k * dt), root_translation += v * dt.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

namespace reenact {

using Isometry3 = Eigen::Isometry3d;
using Vec3 = Eigen::Vector3d;
using Quat = Eigen::Quaterniond;
using MatX = Eigen::MatrixXd;
using VecX = Eigen::VectorXd;
// N x 3 points, row-major so a numpy (N, 3) array maps onto it without a copy.
using Points3 = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

enum class JointType { Root, Ball, Hinge };
enum class SolidType { TaperedCylinder, Ellipsoid, Capsule };

// A solid in the segment frame, from y = 0 to y = length along +Y; radii are (x, z) half-axes at
// the base and at the tip (equal for a capsule / ellipsoid's single radius pair).
//  - TaperedCylinder: elliptic cross-section with half-axes lerp(radii_base, radii_tip, y/length),
//    flat end caps.
//  - Ellipsoid: centre (0, length/2, 0), half-axes (radii_base.x, length/2, radii_base.y).
//  - Capsule: radius r = radii_base.x, axis from y = r to y = length - r, so it also spans
//    [0, length].
struct Solid {
  SolidType type = SolidType::TaperedCylinder;
  double length = 0.0;
  Eigen::Vector2d radii_base{0.05, 0.05};
  Eigen::Vector2d radii_tip{0.05, 0.05};
};

struct Segment {
  std::string name;
  int parent = -1;                       // index of the parent segment; -1 for the root
  Isometry3 parent_from_segment_rest = Isometry3::Identity();
  JointType joint = JointType::Ball;
  Vec3 hinge_axis = Vec3::UnitX();       // in the segment frame, for Hinge
  Vec3 lower_limit = Vec3::Constant(-M_PI);  // limits on the rotation vector log(R_k)
  Vec3 upper_limit = Vec3::Constant(M_PI);   // (hinge: component 0 is the angle)
  Solid solid;
  int idx_v = 0;                         // first column of this joint in qdot / Jacobians
  int nv = 3;                            // Root 6, Ball 3, Hinge 1
};

// A named point rigidly attached to a segment (joint centres and tips of the standard human:
// evaluation against mocap joints, overlays, 2D alignment markers).
struct Landmark {
  std::string name;
  int segment = 0;
  Vec3 p_segment = Vec3::Zero();
};

struct Model {
  std::vector<Segment> segments;         // depth-first: parent index < own index
  int nv = 0;
  std::vector<std::vector<int>> support; // per segment: its ancestors from the root, then itself
  std::vector<Landmark> landmarks;

  int landmark_index(const std::string& name) const;  // -1 if absent

  int segment_index(const std::string& name) const;  // -1 if absent
  int add_segment(const Segment& s);     // appends, fills idx_v/nv, checks parent order
  std::size_t size() const { return segments.size(); }
};

struct Pose {
  std::vector<Quat> rotations;           // one per segment, relative to rest
  Vec3 root_translation = Vec3::Zero();  // world position of the root joint

  static Pose rest(const Model& model);
};

// Named rest positions of the standard human's joints (world, metres) from which a model is
// built: pelvis, abdomen, chest, neck, head, head_top, {left,right}_{shoulder,elbow,wrist,
// hand_tip,hip,knee,ankle,toe}. Missing names get the standard human's positions fitted
// (scale + translation) to the present ones. These names are also the model's landmarks.
struct HumanJoints {
  std::vector<std::string> names;
  std::vector<Vec3> positions;
};

// Standard human segments (17), Blender-style side suffixes:
//   pelvis (root), abdomen, chest, neck, head,
//   upper_arm.L forearm.L hand.L, upper_arm.R forearm.R hand.R,
//   thigh.L shin.L foot.L, thigh.R shin.R foot.R
// Segment frames: +Y along the bone; +Z = the bone's "flexion side" made orthogonal to Y
// (forward -Y_world for torso, neck, head and arms; backward +Y_world for thigh and shin;
// down -Z_world for the foot); X = Y x Z. So at rest the torso and legs have X = +X_world
// (Blender's roll 0) and elbows/knees are hinges about +X with flexion positive.
// The standard human's left side (.L) is at +X.
// The standard human (17 segments), `height` metres tall, facing -Y, arms in an A-pose.
Model standard_human(double height = 1.75);
HumanJoints standard_human_joints(double height = 1.75);
// The same topology with segment lengths/directions from measured rest joint positions
// (a BVH skeleton's or an armature's).
Model human_from_joints(const HumanJoints& joints);

}  // namespace reenact

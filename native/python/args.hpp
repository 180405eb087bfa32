// Conversions shared by the bindings (bind_<area>.cpp): numpy arrays of a given shape, finite,
// with a ValueError that names the argument ("argument 'p' must have shape (3,), got (4,)");
// transforms, points, segments, poses. Conversions only: the logic lives in native/src.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cmath>
#include <initializer_list>
#include <sstream>
#include <string>

#include <string>
#include <vector>

#include "reenact/kinematics.hpp"

namespace reenact_py {

namespace py = pybind11;
using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

inline std::string shape_str(const py::array& a) {
  std::ostringstream s;
  s << "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s << (i ? ", " : "") << a.shape(i);
  if (a.ndim() == 1) s << ",";
  s << ")";
  return s.str();
}

// Checks ndim and the fixed sizes (-1 = any) and that every value is finite; returns the array.
// `expect` is the shape as the message shows it.
inline Array array_arg(const py::handle& obj, const std::string& name, std::initializer_list<py::ssize_t> shape,
                       const char* expect) {
  Array a;
  try {
    a = Array::ensure(obj);
  } catch (...) {
  }
  if (!a) throw py::value_error("argument '" + name + "' must be a float array of shape " + expect);
  bool ok = a.ndim() == static_cast<py::ssize_t>(shape.size());
  py::ssize_t i = 0;
  for (py::ssize_t s : shape) {
    if (ok && s >= 0 && a.shape(i) != s) ok = false;
    ++i;
  }
  if (!ok) throw py::value_error("argument '" + name + "' must have shape " + expect + ", got " + shape_str(a));
  for (py::ssize_t k = 0; k < a.size(); ++k)
    if (!std::isfinite(a.data()[k])) throw py::value_error("argument '" + name + "' contains NaN or inf");
  return a;
}

inline reenact::Vec3 vec3_arg(const py::handle& obj, const std::string& name) {
  Array a = array_arg(obj, name, {3}, "(3,)");
  return reenact::Vec3(a.at(0), a.at(1), a.at(2));
}

using namespace reenact;

inline Isometry3 iso_arg(const py::handle& obj, const char* name) {
  Array a = array_arg(obj, name, {4, 4}, "(4, 4)");
  Eigen::Matrix4d M = Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(a.data());
  if ((M.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-9)
    throw py::value_error(std::string("argument '") + name + "' must be a rigid 4x4 transform (last row 0 0 0 1)");
  const Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-5 || R.determinant() < 0)
    throw py::value_error(std::string("argument '") + name + "' must be a rigid transform (orthonormal rotation)");
  Isometry3 T = Isometry3::Identity();
  // Re-orthonormalise: Blender matrices carry float32 noise.
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  T.linear() = svd.matrixU() * svd.matrixV().transpose();
  T.translation() = M.topRightCorner<3, 1>();
  return T;
}

inline Points3 points_arg(const py::handle& obj, const char* name) {
  Array a = array_arg(obj, name, {-1, 3}, "(N, 3)");
  return Eigen::Map<const Points3>(a.data(), a.shape(0), 3);
}

inline Eigen::Matrix4d to_mat4(const Isometry3& T) { return T.matrix(); }

inline py::array_t<double> stack_mat4(const std::vector<Isometry3>& Ts) {
  py::array_t<double> out({static_cast<py::ssize_t>(Ts.size()), py::ssize_t(4), py::ssize_t(4)});
  auto r = out.mutable_unchecked<3>();
  for (std::size_t k = 0; k < Ts.size(); ++k) {
    const Eigen::Matrix4d M = Ts[k].matrix();
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) r(k, i, j) = M(i, j);
  }
  return out;
}

inline int segment_arg(const Model& m, const py::object& seg, const char* name) {
  if (py::isinstance<py::str>(seg)) {
    const std::string s = seg.cast<std::string>();
    const int k = m.segment_index(s);
    if (k < 0) throw py::value_error(std::string("argument '") + name + "': no segment named '" + s + "'");
    return k;
  }
  long long k = -1;
  try {
    k = seg.cast<long long>();
  } catch (const py::cast_error&) {
    throw py::value_error(std::string("argument '") + name + "' must be a segment name or index");
  }
  if (k < 0 || k >= static_cast<long long>(m.size()))
    throw py::value_error(std::string("argument '") + name + "': segment index " + std::to_string(k) +
                          " out of range 0.." + std::to_string(m.size() - 1));
  return static_cast<int>(k);
}

inline Eigen::VectorXi segments_arg(const Model& m, const py::handle& obj, py::ssize_t n, const char* name) {
  py::array_t<int, py::array::c_style | py::array::forcecast> a;
  try {
    a = py::array_t<int, py::array::c_style | py::array::forcecast>::ensure(obj);
  } catch (...) {
  }
  if (!a || a.ndim() != 1 || a.shape(0) != n)
    throw py::value_error(std::string("argument '") + name + "' must be an int array of shape (" + std::to_string(n) +
                          ",)");
  Eigen::VectorXi v = Eigen::Map<const Eigen::VectorXi>(a.data(), n);
  for (py::ssize_t i = 0; i < n; ++i)
    if (v[i] < 0 || v[i] >= static_cast<int>(m.size()))
      throw py::value_error(std::string("argument '") + name + "': segment index " + std::to_string(v[i]) +
                            " out of range");
  return v;
}

inline void check_pose_arg(const Model& m, const Pose& p, const char* name) {
  if (p.rotations.size() != m.size())
    throw py::value_error(std::string("argument '") + name + "' has " + std::to_string(p.rotations.size()) +
                          " rotations, the model has " + std::to_string(m.size()) + " segments");
}

inline VecX qdot_arg(const Model& m, const py::handle& obj, const char* name) {
  Array a = array_arg(obj, name, {m.nv}, ("(" + std::to_string(m.nv) + ",)").c_str());
  return Eigen::Map<const VecX>(a.data(), m.nv);
}

inline void check_finite(double v, const char* name) {
  if (!std::isfinite(v)) throw py::value_error(std::string("argument '") + name + "' must be finite");
}

inline Data evaluated(const Model& m, const Pose& p, const char* name = "pose") {
  check_pose_arg(m, p, name);
  Data d(m);
  forward_kinematics(m, d, p);
  return d;
}

inline const char* joint_name(JointType t) {
  return t == JointType::Root ? "root" : t == JointType::Ball ? "ball" : "hinge";
}
inline const char* solid_name(SolidType t) {
  return t == SolidType::TaperedCylinder ? "tapered_cylinder" : t == SolidType::Ellipsoid ? "ellipsoid" : "capsule";
}

inline py::dict solid_dict(const Solid& s) {
  py::dict d;
  d["type"] = solid_name(s.type);
  d["length"] = s.length;
  d["radii_base"] = Eigen::Vector2d(s.radii_base);
  d["radii_tip"] = Eigen::Vector2d(s.radii_tip);
  return d;
}

inline Solid solid_from_dict(const py::dict& d) {
  Solid s;
  const std::string t = d.contains("type") ? d["type"].cast<std::string>() : "tapered_cylinder";
  if (t == "tapered_cylinder") s.type = SolidType::TaperedCylinder;
  else if (t == "ellipsoid") s.type = SolidType::Ellipsoid;
  else if (t == "capsule") s.type = SolidType::Capsule;
  else throw py::value_error("solid type must be tapered_cylinder, ellipsoid or capsule, got '" + t + "'");
  if (!d.contains("length")) throw py::value_error("solid needs 'length'");
  try {
    s.length = d["length"].cast<double>();
  } catch (const py::cast_error&) {
    throw py::value_error("solid 'length' must be a number");
  }
  if (!std::isfinite(s.length)) throw py::value_error("solid 'length' must be finite");
  if (d.contains("radii_base")) {
    Array a = array_arg(d["radii_base"], "radii_base", {2}, "(2,)");
    s.radii_base = Eigen::Vector2d(a.at(0), a.at(1));
  }
  s.radii_tip = s.radii_base;
  if (d.contains("radii_tip")) {
    Array a = array_arg(d["radii_tip"], "radii_tip", {2}, "(2,)");
    s.radii_tip = Eigen::Vector2d(a.at(0), a.at(1));
  }
  if (!(s.length > 0) || (s.radii_base.array() < 0).any() || (s.radii_tip.array() < 0).any())
    throw py::value_error("solid length must be > 0 and radii >= 0");
  return s;
}

// A pose: a Pose or a (3 + 4 n,) array [root translation, wxyz per segment].
inline Pose pose_arg(const Model& m, const py::handle& obj, const std::string& name) {
  Pose p;
  if (py::isinstance<Pose>(obj)) {
    p = obj.cast<Pose>();
  } else {
    Array a = array_arg(obj, name, {py::ssize_t(3 + 4 * m.size())}, "(3 + 4 n,) = [t, wxyz per segment]");
    p.root_translation = Vec3(a.at(0), a.at(1), a.at(2));
    for (std::size_t k = 0; k < m.size(); ++k) {
      Quat q(a.at(3 + 4 * k), a.at(4 + 4 * k), a.at(5 + 4 * k), a.at(6 + 4 * k));
      if (!(q.norm() > 1e-9)) throw py::value_error("argument '" + name + "': quaternion " + std::to_string(k) + " is zero");
      p.rotations.push_back(q.normalized());
    }
  }
  if (p.rotations.size() != m.size())
    throw py::value_error("argument '" + name + "' has " + std::to_string(p.rotations.size()) + " rotations, model has " +
                          std::to_string(m.size()) + " segments");
  return p;
}

inline py::array_t<double> poses_array(const std::vector<Pose>& poses, std::size_t n) {
  py::array_t<double> out({py::ssize_t(poses.size()), py::ssize_t(3 + 4 * n)});
  auto a = out.mutable_unchecked<2>();
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const Pose& p = poses[i];
    for (int c = 0; c < 3; ++c) a(i, c) = p.root_translation[c];
    for (std::size_t k = 0; k < n; ++k) {
      const Quat& q = p.rotations[k];
      a(i, 3 + 4 * k) = q.w();
      a(i, 4 + 4 * k) = q.x();
      a(i, 5 + 4 * k) = q.y();
      a(i, 6 + 4 * k) = q.z();
    }
  }
  return out;
}

}  // namespace reenact_py

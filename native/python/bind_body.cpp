// Python face of the robot model: Model, Pose, Camera and the free functions over them.
// numpy in, numpy out; every array argument's shape is checked and a ValueError names it.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <limits>
#include <sstream>

#include "args.hpp"
#include "reenact/body.hpp"
#include "reenact/camera.hpp"
#include "reenact/collision.hpp"
#include "reenact/visibility.hpp"

namespace py = pybind11;
using namespace reenact;

namespace {

using reenact_py::Array;
using reenact_py::array_arg;
using reenact_py::shape_str;
using reenact_py::vec3_arg;

Isometry3 iso_arg(const py::handle& obj, const char* name) {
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

Points3 points_arg(const py::handle& obj, const char* name) {
  Array a = array_arg(obj, name, {-1, 3}, "(N, 3)");
  return Eigen::Map<const Points3>(a.data(), a.shape(0), 3);
}

Eigen::Matrix4d to_mat4(const Isometry3& T) { return T.matrix(); }

py::array_t<double> stack_mat4(const std::vector<Isometry3>& Ts) {
  py::array_t<double> out({static_cast<py::ssize_t>(Ts.size()), py::ssize_t(4), py::ssize_t(4)});
  auto r = out.mutable_unchecked<3>();
  for (std::size_t k = 0; k < Ts.size(); ++k) {
    const Eigen::Matrix4d M = Ts[k].matrix();
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) r(k, i, j) = M(i, j);
  }
  return out;
}

int segment_arg(const Model& m, const py::object& seg, const char* name) {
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

Eigen::VectorXi segments_arg(const Model& m, const py::handle& obj, py::ssize_t n, const char* name) {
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

void check_pose_arg(const Model& m, const Pose& p, const char* name) {
  if (p.rotations.size() != m.size())
    throw py::value_error(std::string("argument '") + name + "' has " + std::to_string(p.rotations.size()) +
                          " rotations, the model has " + std::to_string(m.size()) + " segments");
}

VecX qdot_arg(const Model& m, const py::handle& obj, const char* name) {
  Array a = array_arg(obj, name, {m.nv}, ("(" + std::to_string(m.nv) + ",)").c_str());
  return Eigen::Map<const VecX>(a.data(), m.nv);
}

const char* joint_name(JointType t) {
  return t == JointType::Root ? "root" : t == JointType::Ball ? "ball" : "hinge";
}
const char* solid_name(SolidType t) {
  return t == SolidType::TaperedCylinder ? "tapered_cylinder" : t == SolidType::Ellipsoid ? "ellipsoid" : "capsule";
}

py::dict solid_dict(const Solid& s) {
  py::dict d;
  d["type"] = solid_name(s.type);
  d["length"] = s.length;
  d["radii_base"] = Eigen::Vector2d(s.radii_base);
  d["radii_tip"] = Eigen::Vector2d(s.radii_tip);
  return d;
}

Solid solid_from_dict(const py::dict& d) {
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

py::array_t<double> pose_rotations(const Pose& p) {
  py::array_t<double> out({static_cast<py::ssize_t>(p.rotations.size()), py::ssize_t(4)});
  auto r = out.mutable_unchecked<2>();
  for (std::size_t k = 0; k < p.rotations.size(); ++k) {
    r(k, 0) = p.rotations[k].w();
    r(k, 1) = p.rotations[k].x();
    r(k, 2) = p.rotations[k].y();
    r(k, 3) = p.rotations[k].z();
  }
  return out;
}

void set_pose_rotations(Pose& p, const py::handle& obj) {
  Array a = array_arg(obj, "rotations", {-1, 4}, "(n, 4) wxyz");
  std::vector<Quat> q(a.shape(0));
  for (py::ssize_t k = 0; k < a.shape(0); ++k) {
    Quat v(a.at(k, 0), a.at(k, 1), a.at(k, 2), a.at(k, 3));
    const double n = v.norm();
    if (!(n > 1e-9)) throw py::value_error("argument 'rotations': quaternion " + std::to_string(k) + " is zero");
    q[k] = Quat(v.coeffs() / n);
  }
  p.rotations = std::move(q);
}

// Attribute writes go through Camera::validate too, so a camera never holds NaN or a zero size.
template <typename T>
void set_camera_field(Camera& c, T Camera::*field, T value) {
  Camera trial = c;
  trial.*field = value;
  try {
    trial.validate();
  } catch (const std::invalid_argument& e) {
    throw py::value_error(e.what());
  }
  c = trial;
}

void check_finite(double v, const char* name) {
  if (!std::isfinite(v)) throw py::value_error(std::string("argument '") + name + "' must be finite");
}

Data evaluated(const Model& m, const Pose& p, const char* name = "pose") {
  check_pose_arg(m, p, name);
  Data d(m);
  forward_kinematics(m, d, p);
  return d;
}

}  // namespace

namespace {

py::dict samples_dict(const std::vector<SurfaceSample>& v) {
  const py::ssize_t n = static_cast<py::ssize_t>(v.size());
  py::array_t<int> seg(n);
  py::array_t<double> p({n, py::ssize_t(3)}), nn({n, py::ssize_t(3)});
  auto rs = seg.mutable_unchecked<1>();
  auto rp = p.mutable_unchecked<2>();
  auto rn = nn.mutable_unchecked<2>();
  for (py::ssize_t i = 0; i < n; ++i) {
    rs(i) = v[i].segment;
    for (int a = 0; a < 3; ++a) {
      rp(i, a) = v[i].p_segment[a];
      rn(i, a) = v[i].n_segment[a];
    }
  }
  py::dict d;
  d["segments"] = seg;
  d["p_segment"] = p;
  d["normals"] = nn;
  return d;
}

void wrap_visibility(py::module_& m) {
  m.def("sample_surface",
        [](const Model& mo, const Pose& p, const Camera& c, double ppp) {
          if (!(ppp > 0)) throw py::value_error("argument 'points_per_pixel' must be > 0");
          const Data d = evaluated(mo, p);
          std::vector<SurfaceSample> out;
          sample_surface(mo, d, c, ppp, out);
          return samples_dict(out);
        },
        py::arg("model"), py::arg("pose"), py::arg("camera"), py::arg("points_per_pixel") = 1.0,
        "points over the solids, about points_per_pixel per pixel of projected area: "
        "dict(segments (N,), p_segment (N,3), normals (N,3)) in segment frames");
  m.def("visible_points",
        [](const Model& mo, const Pose& p, const Camera& c, double ppp, double depth_tolerance, int silhouette_margin,
           double depth_jump, double grazing_cos, bool drop_silhouette) {
          if (!(ppp > 0)) throw py::value_error("argument 'points_per_pixel' must be > 0");
          if (!(depth_tolerance >= 0) || !std::isfinite(depth_tolerance))
            throw py::value_error("argument 'depth_tolerance' must be finite and >= 0");
          if (!(depth_jump >= 0) || !std::isfinite(depth_jump))
            throw py::value_error("argument 'depth_jump' must be finite and >= 0");
          check_finite(grazing_cos, "grazing_cos");
          if (silhouette_margin < 0 || silhouette_margin > 64)
            throw py::value_error("argument 'silhouette_margin' must be 0..64 pixels");
          const Data d = evaluated(mo, p);
          std::vector<SurfaceSample> samples;
          sample_surface(mo, d, c, ppp, samples);
          BodyRaster raster(mo);
          std::vector<VisiblePoint> vis;
          {
            py::gil_scoped_release release;
            raster.render(mo, d, c);
            VisibilityOptions o;
            o.depth_tolerance = depth_tolerance;
            o.silhouette_margin = silhouette_margin;
            o.depth_jump = depth_jump;
            o.grazing_cos = grazing_cos;
            o.drop_silhouette = drop_silhouette;
            visible_points(mo, d, c, samples, raster, o, vis);
          }
          const py::ssize_t n = static_cast<py::ssize_t>(vis.size());
          py::array_t<int> seg(n);
          py::array_t<double> ps({n, py::ssize_t(3)}), pw({n, py::ssize_t(3)}), px({n, py::ssize_t(2)}), dep(n);
          py::array_t<bool> sil(n);
          auto a = seg.mutable_unchecked<1>();
          auto b = ps.mutable_unchecked<2>();
          auto e = pw.mutable_unchecked<2>();
          auto f = px.mutable_unchecked<2>();
          auto g = dep.mutable_unchecked<1>();
          auto h = sil.mutable_unchecked<1>();
          for (py::ssize_t i = 0; i < n; ++i) {
            a(i) = vis[i].segment;
            for (int k = 0; k < 3; ++k) {
              b(i, k) = vis[i].p_segment[k];
              e(i, k) = vis[i].p_world[k];
            }
            f(i, 0) = vis[i].pixel.x();
            f(i, 1) = vis[i].pixel.y();
            g(i) = vis[i].depth;
            h(i) = vis[i].near_silhouette;
          }
          py::dict out;
          out["segments"] = seg;
          out["p_segment"] = ps;
          out["p_world"] = pw;
          out["pixels"] = px;
          out["depth"] = dep;
          out["near_silhouette"] = sil;
          return out;
        },
        py::arg("model"), py::arg("pose"), py::arg("camera"), py::arg("points_per_pixel") = 1.0,
        py::arg("depth_tolerance") = 0.01, py::arg("silhouette_margin") = 2, py::arg("depth_jump") = 0.05,
        py::arg("grazing_cos") = 0.15, py::arg("drop_silhouette") = false,
        "visible surface samples: dict(segments, p_segment, p_world, pixels, depth, near_silhouette)");
  m.def("render_labels",
        [](const Model& mo, const Pose& p, const Camera& c, bool with_surface) {
          const Data d = evaluated(mo, p);
          BodyRaster raster(mo);
          {
            py::gil_scoped_release release;
            raster.render(mo, d, c);
          }
          const py::ssize_t h = c.height, w = c.width;
          py::array_t<std::int16_t> label({h, w});
          py::array_t<float> depth({h, w});
          std::copy(raster.label().begin(), raster.label().end(), label.mutable_data());
          std::copy(raster.depth().begin(), raster.depth().end(), depth.mutable_data());
          if (!with_surface) return py::make_tuple(label, depth);
          py::array_t<float> surf({h, w, py::ssize_t(3)});
          float* out = surf.mutable_data();
          std::fill(out, out + h * w * 3, std::numeric_limits<float>::quiet_NaN());
          for (int y = raster.y0; y < raster.y1; ++y)
            for (int x = raster.x0; x < raster.x1; ++x) {
              int seg;
              Vec3 ps;
              double z;
              if (raster.surface_at(d, c, x, y, seg, ps, z))
                for (int k = 0; k < 3; ++k) out[(static_cast<py::ssize_t>(y) * w + x) * 3 + k] = static_cast<float>(ps[k]);
            }
          return py::make_tuple(label, depth, surf);
        },
        py::arg("model"), py::arg("pose"), py::arg("camera"), py::arg("with_surface") = false,
        "(label (h,w) int16 segment or -1, depth (h,w) float32 camera z or inf[, p_segment (h,w,3) float32, NaN "
        "on background]) from the z-buffer of the solids");
}

void wrap_collision(py::module_& m) {
  m.def("solid_distance",
        [](const py::dict& a, const py::handle& wa, const py::dict& b, const py::handle& wb) {
          Vec3 ca, cb;
          const double d = solid_distance(solid_from_dict(a), iso_arg(wa, "world_from_a"), solid_from_dict(b),
                                          iso_arg(wb, "world_from_b"), &ca, &cb);
          return py::make_tuple(d, ca, cb);
        },
        py::arg("solid_a"), py::arg("world_from_a"), py::arg("solid_b"), py::arg("world_from_b"),
        "(signed distance, closest point on a, closest point on b); negative = interpenetration. Solids are "
        "dicts as Model.solid() returns; approximated by swept spheres");
  m.def("body_distances",
        [](const Model& ma, const Pose& pa, const Model& mb, const Pose& pb) {
          const Data da = evaluated(ma, pa, "pose_a"), db = evaluated(mb, pb, "pose_b");
          MatX out;
          body_distances(ma, da, mb, db, out);
          return out;
        },
        py::arg("model_a"), py::arg("pose_a"), py::arg("model_b"), py::arg("pose_b"),
        "(n_a, n_b) signed distances between every segment solid of A and of B");
  m.def("point_distances",
        [](const Model& mo, const Pose& p, const py::handle& pts) {
          const Points3 P = points_arg(pts, "points");
          const Data d = evaluated(mo, p);
          MatX out(P.rows(), static_cast<Eigen::Index>(mo.size()));
          for (std::size_t k = 0; k < mo.size(); ++k) {
            const SweptSphere s = swept_sphere_of(mo.segments[k].solid, d.world_from_segment[k]);
            for (Eigen::Index i = 0; i < P.rows(); ++i) {
              SweptSphere q;
              q.a = q.b = P.row(i).transpose();
              out(i, static_cast<Eigen::Index>(k)) = swept_sphere_distance(s, q);
            }
          }
          return out;
        },
        py::arg("model"), py::arg("pose"), py::arg("points"),
        "(N, n) signed distance from each point to each segment's solid (subtract a prop's radius for spheres)");
  m.def("swept_spheres",
        [](const Model& mo, const Pose& p) {
          const Data d = evaluated(mo, p);
          const Eigen::Index n = static_cast<Eigen::Index>(mo.size());
          Points3 A(n, 3), B(n, 3);
          VecX ra(n), rb(n);
          for (Eigen::Index k = 0; k < n; ++k) {
            const SweptSphere s = swept_sphere_of(mo.segments[k].solid, d.world_from_segment[k]);
            A.row(k) = s.a.transpose();
            B.row(k) = s.b.transpose();
            ra[k] = s.ra;
            rb[k] = s.rb;
          }
          return py::make_tuple(A, B, ra, rb);
        },
        py::arg("model"), py::arg("pose"),
        "the collision stand-ins: (axis start (n,3), axis end (n,3), radius at start (n,), at end (n,))");
}

}  // namespace

void wrap_body(py::module_& m) {
  // ------------------------------------------------------------------ Model
  py::class_<Model>(m, "Model",
                    "Robot model (seed 2.1): segments in depth-first order, joints, limits, solids.\n"
                    "World Z up, metres, facing -Y; segment frame +Y along the bone (Blender bone rest).")
      .def(py::init<>())
      .def_property_readonly("segment_names",
                             [](const Model& mo) {
                               std::vector<std::string> v;
                               for (const auto& s : mo.segments) v.push_back(s.name);
                               return v;
                             })
      .def_property_readonly("parents",
                             [](const Model& mo) {
                               std::vector<int> v;
                               for (const auto& s : mo.segments) v.push_back(s.parent);
                               return v;
                             })
      .def_property_readonly("joint_types",
                             [](const Model& mo) {
                               std::vector<std::string> v;
                               for (const auto& s : mo.segments) v.push_back(joint_name(s.joint));
                               return v;
                             })
      .def_property_readonly("idx_v",
                             [](const Model& mo) {
                               std::vector<int> v;
                               for (const auto& s : mo.segments) v.push_back(s.idx_v);
                               return v;
                             },
                             "first qdot column of each segment's joint")
      .def_property_readonly("nv_per_segment",
                             [](const Model& mo) {
                               std::vector<int> v;
                               for (const auto& s : mo.segments) v.push_back(s.nv);
                               return v;
                             })
      .def_readonly("nv", &Model::nv)
      .def_property_readonly("landmark_names",
                             [](const Model& mo) {
                               std::vector<std::string> v;
                               for (const auto& l : mo.landmarks) v.push_back(l.name);
                               return v;
                             })
      .def("landmark", [](const Model& mo, const std::string& name) {
             const int i = mo.landmark_index(name);
             if (i < 0) throw py::value_error("no landmark named '" + name + "'");
             return py::make_tuple(mo.landmarks[i].segment, Vec3(mo.landmarks[i].p_segment));
           }, "(segment index, point in segment frame) of a named landmark")
      .def("__len__", &Model::size)
      .def("segment_index", &Model::segment_index, "index of a segment by name, -1 if absent")
      .def("parent_from_segment_rest",
           [](const Model& mo, const py::object& seg) {
             return to_mat4(mo.segments[segment_arg(mo, seg, "segment")].parent_from_segment_rest);
           })
      .def("world_from_segment_rest",
           [](const Model& mo, const py::object& seg) {
             const Data d = evaluated(mo, Pose::rest(mo));
             return to_mat4(d.world_from_segment[segment_arg(mo, seg, "segment")]);
           })
      .def("solid", [](const Model& mo, const py::object& seg) { return solid_dict(mo.segments[segment_arg(mo, seg, "segment")].solid); },
           "dict(type, length, radii_base (x, z), radii_tip (x, z)) in the segment frame")
      .def("set_solid",
           [](Model& mo, const py::object& seg, const py::dict& d) {
             mo.segments[segment_arg(mo, seg, "segment")].solid = solid_from_dict(d);
           })
      .def("hinge_axis", [](const Model& mo, const py::object& seg) { return Vec3(mo.segments[segment_arg(mo, seg, "segment")].hinge_axis); })
      .def("limits",
           [](const Model& mo, const py::object& seg) {
             const Segment& s = mo.segments[segment_arg(mo, seg, "segment")];
             return py::make_tuple(Vec3(s.lower_limit), Vec3(s.upper_limit));
           },
           "(lower, upper) on the rotation vector log(R) in the segment frame; hinge: [0] is the angle")
      .def("set_limits",
           [](Model& mo, const py::object& seg, const py::handle& lo, const py::handle& hi) {
             Segment& s = mo.segments[segment_arg(mo, seg, "segment")];
             const Vec3 l = vec3_arg(lo, "lower"), h = vec3_arg(hi, "upper");
             if ((l.array() > h.array()).any()) throw py::value_error("argument 'lower' exceeds 'upper'");
             s.lower_limit = l;
             s.upper_limit = h;
           })
      .def("add_segment",
           [](Model& mo, const std::string& name, int parent, const std::string& joint, const py::handle& pfs,
              const py::handle& hinge_axis, const py::object& solid) {
             Segment s;
             s.name = name;
             s.parent = parent;
             if (joint == "root") s.joint = JointType::Root;
             else if (joint == "ball") s.joint = JointType::Ball;
             else if (joint == "hinge") s.joint = JointType::Hinge;
             else throw py::value_error("argument 'joint' must be root, ball or hinge, got '" + joint + "'");
             s.parent_from_segment_rest = iso_arg(pfs, "parent_from_segment_rest");
             if (!hinge_axis.is_none()) s.hinge_axis = vec3_arg(hinge_axis, "hinge_axis");
             if (!solid.is_none()) s.solid = solid_from_dict(solid.cast<py::dict>());
             try {
               return mo.add_segment(s);
             } catch (const std::invalid_argument& e) {
               throw py::value_error(e.what());
             }
           },
           py::arg("name"), py::arg("parent"), py::arg("joint"), py::arg("parent_from_segment_rest"),
           py::arg("hinge_axis") = py::none(), py::arg("solid") = py::none())
      .def("__repr__", [](const Model& mo) {
        return "<reenact Model: " + std::to_string(mo.size()) + " segments, nv=" + std::to_string(mo.nv) + ">";
      });

  m.def("standard_human", &standard_human, py::arg("height") = 1.75,
        "The standard human (17 segments), `height` metres tall, facing -Y, arms in an A-pose (45 deg down).");
  m.def("standard_human_joints",
        [](double height) {
          const HumanJoints j = standard_human_joints(height);
          Points3 P(j.positions.size(), 3);
          for (std::size_t i = 0; i < j.positions.size(); ++i) P.row(i) = j.positions[i].transpose();
          return py::make_tuple(j.names, P);
        },
        py::arg("height") = 1.75, "(names, positions (N, 3)) of the standard human's rest joints");
  m.def("human_from_joints",
        [](const std::vector<std::string>& names, const py::handle& positions) {
          const Points3 P = points_arg(positions, "positions");
          if (static_cast<std::size_t>(P.rows()) != names.size())
            throw py::value_error("argument 'positions' has " + std::to_string(P.rows()) + " rows for " +
                                  std::to_string(names.size()) + " names");
          HumanJoints j;
          j.names = names;
          for (Eigen::Index i = 0; i < P.rows(); ++i) j.positions.push_back(P.row(i).transpose());
          return human_from_joints(j);
        },
        py::arg("names"), py::arg("positions"),
        "Standard-human topology with lengths/directions from measured rest joints (world, Z up, facing -Y).");

  // ------------------------------------------------------------------ Pose
  py::class_<Pose>(m, "Pose", "Per-segment unit quaternion (wxyz) relative to rest + root translation (world).")
      .def(py::init([](const Model& mo) { return Pose::rest(mo); }), py::arg("model"), "the rest pose")
      .def_property("rotations", &pose_rotations, &set_pose_rotations, "(n, 4) wxyz, relative to rest")
      .def_property(
          "root_translation", [](const Pose& p) { return Vec3(p.root_translation); },
          [](Pose& p, const py::handle& v) { p.root_translation = vec3_arg(v, "root_translation"); })
      .def("to_array",
           [](const Pose& p) {
             VecX a(3 + 4 * p.rotations.size());
             a.head<3>() = p.root_translation;
             for (std::size_t k = 0; k < p.rotations.size(); ++k)
               a.segment<4>(3 + 4 * k) << p.rotations[k].w(), p.rotations[k].x(), p.rotations[k].y(), p.rotations[k].z();
             return a;
           },
           "flat [tx, ty, tz, (w, x, y, z) per segment]")
      .def_static("from_array",
                  [](const py::handle& obj) {
                    Array a = array_arg(obj, "array", {-1}, "(3 + 4 n,)");
                    if (a.shape(0) < 3 || (a.shape(0) - 3) % 4 != 0)
                      throw py::value_error("argument 'array' must have length 3 + 4 n, got " + std::to_string(a.shape(0)));
                    Pose p;
                    p.root_translation = Vec3(a.at(0), a.at(1), a.at(2));
                    const py::ssize_t n = (a.shape(0) - 3) / 4;
                    for (py::ssize_t k = 0; k < n; ++k) {
                      Quat q(a.at(3 + 4 * k), a.at(4 + 4 * k), a.at(5 + 4 * k), a.at(6 + 4 * k));
                      if (!(q.norm() > 1e-9)) throw py::value_error("argument 'array': quaternion " + std::to_string(k) + " is zero");
                      p.rotations.push_back(q.normalized());
                    }
                    return p;
                  })
      .def("copy", [](const Pose& p) { return Pose(p); })
      .def("__len__", [](const Pose& p) { return p.rotations.size(); })
      .def(py::pickle([](const Pose& p) { return py::make_tuple(pose_rotations(p), Vec3(p.root_translation)); },
                      [](py::tuple t) {
                        Pose p;
                        set_pose_rotations(p, t[0]);
                        p.root_translation = vec3_arg(t[1], "root_translation");
                        return p;
                      }));

  // ------------------------------------------------------------------ kinematics
  m.def("forward_kinematics",
        [](const Model& mo, const Pose& p) { return stack_mat4(evaluated(mo, p).world_from_segment); },
        py::arg("model"), py::arg("pose"), "world_from_segment (n, 4, 4)");
  m.def("joint_positions",
        [](const Model& mo, const Pose& p) {
          const Data d = evaluated(mo, p);
          std::vector<std::string> names;
          for (const auto& l : mo.landmarks) names.push_back(l.name);
          return py::make_tuple(names, landmark_positions(mo, d));
        },
        py::arg("model"), py::arg("pose"),
        "(names, positions (N, 3)) of the model's landmarks (standard joint names incl. tips) at the pose");
  m.def("point_jacobian",
        [](const Model& mo, const Pose& p, const py::object& seg, const py::handle& pw, const py::object& camera) {
          const Data d = evaluated(mo, p);
          MatX J(3, mo.nv);
          point_jacobian(mo, d, segment_arg(mo, seg, "segment"), vec3_arg(pw, "p_world"), J);
          // Camera frame (seed eq. 7 with p in camera coordinates): the camera is fixed, so R_cw J.
          if (!camera.is_none()) return MatX(camera.cast<const Camera&>().cam_from_world.linear() * J);
          return J;
        },
        py::arg("model"), py::arg("pose"), py::arg("segment"), py::arg("p_world"), py::arg("camera") = py::none(),
        "J_p_q (3, nv) for a world point rigidly attached to `segment` (index or name), seed eq. 7; "
        "in the camera frame when `camera` is given");
  m.def("points_jacobian",
        [](const Model& mo, const Pose& p, const py::handle& segs, const py::handle& pw) {
          const Points3 P = points_arg(pw, "p_world");
          const Eigen::VectorXi s = segments_arg(mo, segs, P.rows(), "segments");
          const Data d = evaluated(mo, p);
          MatX J(3 * P.rows(), mo.nv);
          points_jacobian(mo, d, s, P, J);
          py::array_t<double> out({static_cast<py::ssize_t>(P.rows()), py::ssize_t(3), static_cast<py::ssize_t>(mo.nv)});
          auto r = out.mutable_unchecked<3>();
          for (Eigen::Index i = 0; i < P.rows(); ++i)
            for (int a = 0; a < 3; ++a)
              for (int c = 0; c < mo.nv; ++c) r(i, a, c) = J(3 * i + a, c);
          return out;
        },
        py::arg("model"), py::arg("pose"), py::arg("segments"), py::arg("p_world"), "(N, 3, nv)");
  m.def("integrate",
        [](const Model& mo, const Pose& p, const py::handle& qdot, double dt) {
          check_pose_arg(mo, p, "pose");
          check_finite(dt, "dt");
          return integrate(mo, p, qdot_arg(mo, qdot, "qdot"), dt);
        },
        py::arg("model"), py::arg("pose"), py::arg("qdot"), py::arg("dt") = 1.0,
        "pose (+) qdot*dt on the manifold: R_k <- R_k exp(omega_k dt), root += v dt");
  m.def("difference",
        [](const Model& mo, const Pose& a, const Pose& b) {
          check_pose_arg(mo, a, "a");
          check_pose_arg(mo, b, "b");
          return difference(mo, a, b);
        },
        py::arg("model"), py::arg("a"), py::arg("b"), "qdot (nv,) with integrate(model, a, qdot) == b");
  m.def("clamp_to_limits",
        [](const Model& mo, const Pose& p) {
          check_pose_arg(mo, p, "pose");
          Pose q = p;
          clamp_to_limits(mo, q);
          return q;
        },
        py::arg("model"), py::arg("pose"), "a copy with every joint's rotation vector clamped to its limits");

  // ------------------------------------------------------------------ Camera
  py::class_<Camera>(m, "Camera",
                     "Pinhole camera, OpenCV convention (x right, y down, z forward): "
                     "pixel = (f x/z + cx, f y/z + cy)")
      .def(py::init([](double f, double cx, double cy, int w, int h, const py::object& cfw) {
             Camera c;
             c.f = f;
             c.cx = cx;
             c.cy = cy;
             c.width = w;
             c.height = h;
             if (!cfw.is_none()) c.cam_from_world = iso_arg(cfw, "cam_from_world");
             try {
               c.validate();
             } catch (const std::invalid_argument& e) {
               throw py::value_error(e.what());
             }
             return c;
           }),
           py::arg("f"), py::arg("cx"), py::arg("cy"), py::arg("width"), py::arg("height"),
           py::arg("cam_from_world") = py::none())
      .def_property("f", [](const Camera& c) { return c.f; }, [](Camera& c, double v) { set_camera_field(c, &Camera::f, v); })
      .def_property("cx", [](const Camera& c) { return c.cx; }, [](Camera& c, double v) { set_camera_field(c, &Camera::cx, v); })
      .def_property("cy", [](const Camera& c) { return c.cy; }, [](Camera& c, double v) { set_camera_field(c, &Camera::cy, v); })
      .def_property("width", [](const Camera& c) { return c.width; }, [](Camera& c, int v) { set_camera_field(c, &Camera::width, v); })
      .def_property("height", [](const Camera& c) { return c.height; }, [](Camera& c, int v) { set_camera_field(c, &Camera::height, v); })
      .def_property(
          "cam_from_world", [](const Camera& c) { return to_mat4(c.cam_from_world); },
          [](Camera& c, const py::handle& v) { c.cam_from_world = iso_arg(v, "cam_from_world"); })
      .def("project",
           [](const Camera& c, const py::handle& pts) {
             const Points3 P = points_arg(pts, "points");
             Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor> px(P.rows(), 2);
             VecX depth(P.rows());
             project_points(c, P, px, depth);
             return py::make_tuple(px, depth);
           },
           py::arg("points"), "(pixels (N, 2), depth (N,)); pixels NaN behind the camera")
      .def("gradient_rows",
           [](const Camera& c, const Model& mo, const Pose& p, const py::handle& segs, const py::handle& pts,
              const py::handle& ex, const py::handle& ey) {
             const Points3 P = points_arg(pts, "p_world");
             const Eigen::VectorXi s = segments_arg(mo, segs, P.rows(), "segments");
             Array ax = array_arg(ex, "E_X", {P.rows()}, "(N,)"), ay = array_arg(ey, "E_Y", {P.rows()}, "(N,)");
             const Data d = evaluated(mo, p);
             MatX rows(P.rows(), mo.nv);
             gradient_rows(c, mo, d, s, P, Eigen::Map<const VecX>(ax.data(), P.rows()),
                           Eigen::Map<const VecX>(ay.data(), P.rows()), rows);
             return rows;
           },
           py::arg("model"), py::arg("pose"), py::arg("segments"), py::arg("p_world"), py::arg("E_X"), py::arg("E_Y"),
           "rows G^T J (N, nv) of seed eq. 5/8")
      .def("pixel_jacobian",
           [](const Camera& c, const Model& mo, const Pose& p, const py::object& seg, const py::handle& pw) {
             const Data d = evaluated(mo, p);
             const Vec3 x = vec3_arg(pw, "p_world");
             MatX J(3, mo.nv);
             point_jacobian(mo, d, segment_arg(mo, seg, "segment"), x, J);
             return MatX(pixel_jacobian(c, x, J));
           },
           py::arg("model"), py::arg("pose"), py::arg("segment"), py::arg("p_world"), "(2, nv) d pixel / d qdot")
      .def("__repr__", [](const Camera& c) {
        return "<reenact Camera f=" + std::to_string(c.f) + " " + std::to_string(c.width) + "x" + std::to_string(c.height) + ">";
      });

  wrap_visibility(m);
  wrap_collision(m);
}

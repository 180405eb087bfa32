// Python face of the robot model (body.hpp): Model, Pose, the standard human.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "args.hpp"
#include "reenact/body.hpp"

namespace py = pybind11;
using namespace reenact;
using namespace reenact_py;

namespace {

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

}  // namespace

void wrap_body(py::module_& m) {
  // ------------------------------------------------------------------ Model
  py::class_<Model>(m, "Model", py::module_local(),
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
  py::class_<Pose>(m, "Pose", py::module_local(), "Per-segment unit quaternion (wxyz) relative to rest + root translation (world).")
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

}

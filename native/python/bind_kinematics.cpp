// Python face of the kinematics (kinematics.hpp): forward kinematics, Jacobians, the pose manifold.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "args.hpp"
#include "reenact/camera.hpp"

namespace py = pybind11;
using namespace reenact;
using namespace reenact_py;

void wrap_kinematics(py::module_& m) {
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
}

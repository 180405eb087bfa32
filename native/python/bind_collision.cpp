// Python face of the interference distances (collision.hpp).
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "args.hpp"
#include "reenact/collision.hpp"

namespace py = pybind11;
using namespace reenact;
using namespace reenact_py;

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

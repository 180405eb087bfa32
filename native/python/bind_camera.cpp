// Python face of the camera (camera.hpp): Camera, projection, eq. 5/8 rows, pixel Jacobians.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "args.hpp"
#include "reenact/camera.hpp"

namespace py = pybind11;
using namespace reenact;
using namespace reenact_py;

namespace {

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

}  // namespace

void wrap_camera(py::module_& m) {
  py::class_<Camera>(m, "Camera", py::module_local(),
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

}

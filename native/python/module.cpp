// reenact._native: thin bindings over the C++ core, one wrap_<area> per file.
#include <pybind11/pybind11.h>

namespace py = pybind11;

void wrap_foundation(py::module_& m);
void wrap_body(py::module_& m);
void wrap_kinematics(py::module_& m);
void wrap_camera(py::module_& m);
void wrap_visibility(py::module_& m);
void wrap_collision(py::module_& m);
void wrap_frames(py::module_& m);
void wrap_align(py::module_& m);
void wrap_track(py::module_& m);
void wrap_damage(py::module_& m);

PYBIND11_MODULE(_native, m) {
  m.doc() = "reenact native core: robot model and tracker";
  m.attr("python_version") = REENACT_PYTHON_VERSION;
  wrap_foundation(m);
  wrap_body(m);
  wrap_kinematics(m);
  wrap_camera(m);
  wrap_visibility(m);
  wrap_collision(m);
  wrap_frames(m);
  wrap_align(m);
  wrap_track(m);
  wrap_damage(m);  // after wrap_track: it adds methods to Clip
}
